# drivers/: file formats, the AgileX codec and base driver, the TOUCAN pipeline, Linux back ends,
# simulated hardware.
foreach(t test_scene test_l7 test_parallel test_agilex_codec test_agilex_base test_toucan test_camera_sources
          test_shm_ring test_mcap test_foxglove_ws test_bridge_link_codec test_sim_outcome test_sim_camera)
  msvs_unit_test(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE msvs_drivers)
endforeach()
msvs_unit_test(test_cube_io test_cube_io.cpp)
target_link_libraries(test_cube_io PRIVATE msvs_drivers msvs_tiff)
if(NOT CMAKE_CROSSCOMPILING)
  msvs_unit_test(test_silios_xml test_silios_xml.cpp)
  target_link_libraries(test_silios_xml PRIVATE msvs_vendor)
endif()
target_link_libraries(test_mcap PRIVATE msvs_zstd)  # zlib's crc32 as the oracle of the checksums
