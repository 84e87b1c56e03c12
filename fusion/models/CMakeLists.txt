# The trained default models, compiled in (msvs' embedded default for --fusion lb). Each .msvsw
# file becomes a byte array; the format's own checks run when it is parsed at start-up.
set(_models encoder_image encoder_gradx encoder_grady)
set(_gen ${CMAKE_CURRENT_BINARY_DIR}/embedded_models.cpp)
# Only the model files that exist (a model not trained yet embeds as empty); re-globbed on build.
file(GLOB _inputs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.msvsw)
add_custom_command(
  OUTPUT ${_gen}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_gen} -DDIR=${CMAKE_CURRENT_SOURCE_DIR} -DMODELS=encoder_image,encoder_gradx,encoder_grady
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake ${_inputs}
  COMMENT "Embedding trained models")
add_library(msvs_models STATIC ${_gen})
target_include_directories(msvs_models PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_models PUBLIC msvs_fusion)
