#include "commands.hpp"

int main(int argc, char** argv) { return msvs::run_cli(argc, argv); }
