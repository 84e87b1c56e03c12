# Configure-time check of the layering (README "Layout", docs/architecture.md): the pure libraries
# control/ and fusion/ include no drivers or firmware header, and the firmware links neither OpenCV
# nor LibTorch. Their host-tool folders (control/bench, fusion/bench, fusion/train) are not libraries
# and are not checked here.
function(msvs_check_pure_folder folder)
  file(GLOB_RECURSE srcs ${CMAKE_SOURCE_DIR}/${folder}/src/* ${CMAKE_SOURCE_DIR}/${folder}/include/*)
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
