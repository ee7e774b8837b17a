// `cloudgi`: the CloudGI command line (client/cli.h).
#include "client/cli.h"

int main(int argc, char** argv) { return cloudgi::CliMain(argc, argv); }
