# The emulated SCOUT MINI (protocol V2) on any CAN interface; static so it runs in the HIL VM.
add_executable(msvs-scout-emu scout_emu_main.cpp)
target_link_libraries(msvs-scout-emu PRIVATE msvs_app msvs_drivers msvs_warnings)
msvs_static_executable(msvs-scout-emu)
