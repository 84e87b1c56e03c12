# Configure-time check of the layering (README "Layout", docs/architecture.md): the pure libraries
# control/ and fusion/ include no drivers or firmware header, and the firmware links neither OpenCV
# nor LibTorch; and no CMake file compiles a source file of another folder (shared pieces are
# targets). Host programs live in tools/.
function(msvs_check_pure_folder folder)
  file(GLOB_RECURSE srcs ${CMAKE_SOURCE_DIR}/${folder}/*.cpp ${CMAKE_SOURCE_DIR}/${folder}/*.hpp)
  foreach(f IN LISTS srcs)
    file(STRINGS ${f} incs REGEX "^[ \t]*#[ \t]*include[ \t]*[<\"]")
    foreach(line IN LISTS incs)
      if(line MATCHES "msvs/drivers/|msvs/firmware/|\"(config|servo_loop|run|commands|console|fusion_factory)\\.hpp\"")
        message(FATAL_ERROR "layering: ${f} (${folder}/, a pure library) includes a drivers or firmware header: ${line}")
      endif()
    endforeach()
  endforeach()
endfunction()

function(msvs_check_no_host_libs target)
  get_target_property(libs ${target} LINK_LIBRARIES)
  foreach(l IN LISTS libs)
    if(l MATCHES "opencv|torch|Torch|visp")
      message(FATAL_ERROR "layering: ${target} links ${l} (the firmware carries no OpenCV, LibTorch or ViSP)")
    endif()
  endforeach()
endfunction()

# Every CMakeLists.txt under the source tree names only its own folder's sources: a path that climbs
# out of the folder or starts at the project root and ends in a C/C++ source is refused.
function(msvs_check_no_foreign_sources)
  file(GLOB_RECURSE lists ${CMAKE_SOURCE_DIR}/CMakeLists.txt)
  foreach(f IN LISTS lists)
    if(f MATCHES "^${CMAKE_SOURCE_DIR}/(build|\\.cache)/")
      continue()
    endif()
    file(STRINGS ${f} lines REGEX "\\.(cpp|cc|c)([ \t)]|$)")
    foreach(line IN LISTS lines)
      if(line MATCHES "(CMAKE_SOURCE_DIR|PROJECT_SOURCE_DIR|msvs_SOURCE_DIR)}/[^ )]*\\.(cpp|cc|c)([ \t)]|$)|\\.\\./[^ )]*\\.(cpp|cc|c)([ \t)]|$)")
        message(FATAL_ERROR "layering: ${f} compiles another folder's source: ${line}")
      endif()
    endforeach()
  endforeach()
endfunction()
