// The baker command line: everything lives in the library so that tests can call it too.
#include "app/cli.h"

int main(int argc, char** argv) { return baker::runCli(argc, argv); }
