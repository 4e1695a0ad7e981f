# hivt_add_subdirectories(dir ...): add_subdirectory() for each folder named, in that order. The
# list is explicit so that a folder is built because someone registered it; a folder beside them
# with a CMakeLists.txt that the list leaves out would build nothing and run no test unnoticed,
# so it stops the configure under HIVT_WERROR (every CI preset) and is a warning otherwise.
function(hivt_add_subdirectories)
  foreach(dir ${ARGN})
    add_subdirectory(${dir})
  endforeach()
  file(GLOB present CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
  file(RELATIVE_PATH here ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  set(severity WARNING)
  if(HIVT_WERROR)
    set(severity SEND_ERROR)
  endif()
  foreach(listfile ${present})
    get_filename_component(dir ${listfile} DIRECTORY)
    get_filename_component(dir ${dir} NAME)
    if(NOT dir IN_LIST ARGN)
      message(${severity} "${here}/${dir}/ has a CMakeLists.txt that ${here}/CMakeLists.txt does not "
                          "list: add it to the hivt_add_subdirectories() call there")
    endif()
  endforeach()
endfunction()
