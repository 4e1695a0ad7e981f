# hivt_set_warnings(target): our warning set on our own targets only; -Werror under HIVT_WERROR.
# clang also checks the lock annotations (ABSL_GUARDED_BY, ABSL_EXCLUSIVE_LOCKS_REQUIRED, ...):
# GCC parses them and checks nothing, so the clang preset is what enforces them.
function(hivt_set_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
    -Wimplicit-fallthrough)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    target_compile_options(${target} PRIVATE -Wthread-safety)
  endif()
  if(HIVT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
