#include "hw/operator.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <string>

#include <fmt/format.h>

#include "core/error.h"
#include "core/log.h"

namespace srf::hw {
namespace {

const char* Instruction(TableContent c) {
  switch (c) {
    case TableContent::kObject:
      return "Place the object on the turntable";
    case TableContent::kEmpty:
      return "Clear the turntable (nothing on it)";
    case TableContent::kTarget:
      return "Place the calibration target on the turntable";
    case TableContent::kMirrorSphere:
      return "Place the mirror sphere on the turntable";
  }
  return "?";
}

class ConsoleOperator : public Operator {
 public:
  explicit ConsoleOperator(bool assume_yes) : assume_yes_(assume_yes) {}
  void Place(TableContent content) override {
    if (assume_yes_) {
      spdlog::info("{} (--yes: not waiting)", Instruction(content));
      return;
    }
    if (!::isatty(STDIN_FILENO))
      throw InputError("<stdin>", "",
                       fmt::format("a terminal to confirm \"{}\"; stdin is not "
                                   "one (pass --yes when the table is set up)",
                                   Instruction(content)));
    // A question the operator must answer is not chatter: it is shown under --quiet as well.
    std::fprintf(ErrorFile(), "%s, then press Enter: ", Instruction(content));
    std::fflush(ErrorFile());
    std::string line;
    if (!std::getline(std::cin, line))
      throw InputError("<stdin>", "", "a confirmation (Enter); stdin was closed");
  }

 private:
  bool assume_yes_;
};

}  // namespace

std::unique_ptr<Operator> MakeConsoleOperator(bool assume_yes) {
  return std::make_unique<ConsoleOperator>(assume_yes);
}

}  // namespace srf::hw
