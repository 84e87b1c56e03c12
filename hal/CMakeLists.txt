# Interfaces and value types only: standard library and Eigen, no OS headers, no state.
add_library(msvs_hal INTERFACE)
target_include_directories(msvs_hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(msvs_hal INTERFACE msvs_eigen)
