# hivt_set_warnings(target): our warning set on our own targets only; -Werror under HIVT_WERROR.
function(hivt_set_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
    -Wimplicit-fallthrough)
  if(HIVT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
