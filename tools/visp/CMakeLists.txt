# ViSP's photometric servo (vpFeatureLuminance) behind a plain interface, for the bench and the eval.
# ViSP 3.5 headers are C++17-only and not warning-clean: this one library is C++17, system includes.
if(VISP_FOUND)
  add_library(msvs_visp_shim STATIC visp_shim.cpp)
  set_target_properties(msvs_visp_shim PROPERTIES CXX_STANDARD 17)
  target_include_directories(msvs_visp_shim SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
  target_include_directories(msvs_visp_shim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(msvs_visp_shim PRIVATE ${VISP_CFLAGS_OTHER})
  target_compile_definitions(msvs_visp_shim INTERFACE MSVS_HAVE_VISP)
  target_link_libraries(msvs_visp_shim PUBLIC ${VISP_LINK_LIBRARIES})
endif()
