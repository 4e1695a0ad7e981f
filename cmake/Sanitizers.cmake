# HIVT_SANITIZE: "address,undefined" (debug preset), "thread" (tsan preset) or empty.
set(HIVT_SANITIZE "" CACHE STRING "Sanitizers for our targets and the binaries that link them")
if(HIVT_SANITIZE)
  add_compile_options(-fsanitize=${HIVT_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${HIVT_SANITIZE})
endif()
