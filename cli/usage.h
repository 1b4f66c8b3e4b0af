#pragma once
// The command line's own errors in the program's form, and the checks behind them:
//   srf: error: --threads: expected an integer >= 0, got "-1"
//   srf: run `srf render --help` for usage
// One line naming the flag as typed and what was expected, then the help of the command the user
// was typing. Unknown commands and flags are answered with the nearest known one.

#include <memory>
#include <string>

#include <CLI/CLI.hpp>

namespace srf::cli {

// Prints a parse error of `root` (after root.parse threw it) to the error output; returns 2.
int ReportUsageError(CLI::App& root, const CLI::ParseError& e);

// The deepest subcommand the parse reached (root when none).
CLI::App* ChosenCommand(CLI::App* root);

// "srf rig show" for the app of `srf rig show`.
std::string CommandPath(const CLI::App* app);

// Every command that takes a rig file takes it both ways, `srf CMD RIG` and `srf CMD --rig RIG`;
// the same file twice is fine, two different ones a usage error. Returns where the parse leaves
// the path ("" when neither was given and the rig is optional).
std::shared_ptr<std::string> AddRigArgument(CLI::App* app, bool required,
                                            const std::string& help = "rig file (rig.yaml)");

// Checks of a flag's value whose messages read as a user writes numbers: "expected an integer
// >= 0, got "-1"", "expected a number from 0.01 to 90, got "95"".
// "A:B" or "I/N" into two integers; false when `s` is not that.
bool ParsePair(const std::string& s, char sep, int* a, int* b);

CLI::Validator IntegerAtLeast(long long min);
CLI::Validator NumberAtLeast(double min);
CLI::Validator IntegerBetween(long long min, long long max);
CLI::Validator NumberBetween(double min, double max);

}  // namespace srf::cli
