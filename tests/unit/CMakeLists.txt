# Unit tests, one folder per layer: each tests one module with its own inputs or fakes.
set(MSVS_TEST_TIER unit)
add_subdirectory(control)
add_subdirectory(fusion)
add_subdirectory(drivers)
add_subdirectory(firmware)
