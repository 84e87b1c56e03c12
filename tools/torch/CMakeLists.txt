# The autoencoder in LibTorch (Debian's libtorch-dev): the trainer's model, the float reference the
# bench compares against, and the equality test against msvs' own engine.
if(Torch_FOUND)
  # LibTorch's headers are not clean under our warning flags: system includes, no -Werror here.
  add_library(msvs_torch STATIC model.cpp torch_encoder.cpp)
  target_include_directories(msvs_torch SYSTEM PUBLIC ${TORCH_INCLUDE_DIRS})
  target_include_directories(msvs_torch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(msvs_torch INTERFACE MSVS_HAVE_TORCH)
  target_link_libraries(msvs_torch PUBLIC msvs_fusion ${TORCH_LIBRARIES} PRIVATE msvs_app)
  add_executable(test_torch_equality test_torch_equality.cpp)
  target_link_libraries(test_torch_equality PRIVATE msvs_torch)
  add_test(NAME torch_equality COMMAND test_torch_equality)
  set_tests_properties(torch_equality PROPERTIES LABELS unit)
else()
  message(STATUS "LibTorch not found: msvs-train and the LibTorch bench column are not built")
endif()
