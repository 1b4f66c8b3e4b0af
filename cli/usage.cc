#include "cli/usage.h"

#include <cmath>
#include <cstdio>
#include <optional>
#include <regex>
#include <vector>

#include <fmt/format.h>

#include "core/log.h"
#include "core/nearest.h"

namespace srf::cli {
namespace {

std::optional<long long> ParseInteger(const std::string& s) {
  try {
    size_t pos = 0;
    const long long v = std::stoll(s, &pos, 10);
    if (pos == s.size()) return v;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

std::optional<double> ParseNumber(const std::string& s) {
  try {
    size_t pos = 0;
    const double v = std::stod(s, &pos);
    if (pos == s.size() && std::isfinite(v)) return v;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

// The flags a command takes: its own and, through fallthrough, every parent's (--quiet ...).
std::vector<std::string> FlagsOf(const CLI::App* app) {
  std::vector<std::string> flags;
  for (const CLI::App* a = app; a != nullptr; a = a->get_parent())
    for (const CLI::Option* o : a->get_options()) {
      for (const std::string& n : o->get_lnames()) flags.push_back("--" + n);
      for (const std::string& n : o->get_snames()) flags.push_back("-" + n);
    }
  return flags;
}

std::vector<std::string> SubcommandsOf(const CLI::App* app) {
  std::vector<std::string> names;
  for (const CLI::App* s : app->get_subcommands([](const CLI::App*) { return true; }))
    names.push_back(s->get_name());
  return names;
}

std::string Joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

// The path of `app` below the program: "rig show" (empty for the program itself).
std::string Below(const CLI::App* app) {
  const std::string path = CommandPath(app);
  return path.size() > 4 ? path.substr(4) : "";
}

// An argument no command or flag took: an unknown flag, an unknown command, or one positional
// too many.
std::string ExtraMessage(const CLI::App* chosen, const std::string& extra) {
  if (!extra.empty() && extra[0] == '-' && extra != "-") {
    const std::string flag = extra.substr(0, extra.find('='));
    return fmt::format("unknown flag {} for `{}`{}", flag, CommandPath(chosen),
                       DidYouMean(flag, FlagsOf(chosen)));
  }
  const std::vector<std::string> subs = SubcommandsOf(chosen);
  if (!subs.empty()) {
    const std::string prefix = chosen->get_parent() ? Below(chosen) + " " : "";
    std::vector<std::string> known;
    for (const std::string& s : subs) known.push_back(prefix + s);
    return fmt::format("unknown command \"{}{}\"{}", prefix, extra,
                       DidYouMean(prefix + extra, known, true));
  }
  return fmt::format("unexpected argument \"{}\" for `{}`", extra, CommandPath(chosen));
}

// CLI11's own wordings (2.1.2) turned into the program's: the flag, what was expected, the value.
std::string Rephrase(const CLI::App* chosen, const CLI::ParseError& e) {
  std::string what = e.what();
  std::smatch m;
  static const std::regex kConversion(R"(Could not convert: (\S+) = (.*))");
  static const std::regex kNotAllowed(R"(The value (.*) is not an allowed value for (\S+))");
  static const std::regex kMissingValue(R"((\S+): \d+ required (\S+) missing)");
  std::string flag, value;
  if (std::regex_match(what, m, kConversion)) {
    flag = m[1];
    value = m[2];
  } else if (std::regex_match(what, m, kNotAllowed)) {
    value = m[1];
    flag = m[2];
  } else if (std::regex_match(what, m, kMissingValue)) {
    return fmt::format("{}: expected a value ({}) after it", m[1].str(), m[2].str());
  } else if (what == "A subcommand is required" ||
             what.rfind("Requires at least 1 subcommand", 0) == 0) {
    return fmt::format("`{}` needs a command: {}", CommandPath(chosen),
                       Joined(SubcommandsOf(chosen)));
  } else {
    return what;
  }
  std::string type;
  for (const CLI::App* a = chosen; a != nullptr && type.empty(); a = a->get_parent())
    if (const CLI::Option* o = a->get_option_no_throw(flag)) type = o->get_type_name();
  const char* expected = type == "INT"                         ? "an integer"
                         : type == "FLOAT" || type == "NUM"    ? "a number"
                         : type == "BOOLEAN" || type == "BOOL" ? "true or false"
                                                               : "another value";
  return fmt::format("{}: expected {}, got \"{}\"", flag, expected, value);
}

CLI::Validator Check(std::string description, std::function<std::string(std::string&)> f) {
  return CLI::Validator(std::move(f), std::move(description));
}

}  // namespace

CLI::App* ChosenCommand(CLI::App* root) {
  CLI::App* app = root;
  for (;;) {
    const std::vector<CLI::App*> parsed = app->get_subcommands();
    if (parsed.empty()) return app;
    app = parsed.front();
  }
}

std::string CommandPath(const CLI::App* app) {
  std::string path;
  for (const CLI::App* a = app; a != nullptr; a = a->get_parent())
    path = a->get_name() + (path.empty() ? "" : " " + path);
  return path;
}

int ReportUsageError(CLI::App& root, const CLI::ParseError& e) {
  const CLI::App* chosen = ChosenCommand(&root);
  std::string message;
  // An argument nothing took explains the rest (a misspelt flag leaves its value over and a
  // required flag unset), so it is named first.
  const std::vector<std::string> extras = root.remaining(true);
  if (!extras.empty())
    message = ExtraMessage(chosen, extras.front());
  else
    message = Rephrase(chosen, e);
  std::fprintf(ErrorFile(), "srf: error: %s\n", message.c_str());
  std::fprintf(ErrorFile(), "srf: run `%s --help` for usage\n", CommandPath(chosen).c_str());
  return 2;
}

std::shared_ptr<std::string> AddRigArgument(CLI::App* app, bool required, const std::string& help) {
  auto rig = std::make_shared<std::string>();
  auto positional = std::make_shared<std::string>();
  auto flag = std::make_shared<std::string>();
  app->add_option("rig", *positional, help + "; or --rig");
  app->add_option("--rig", *flag, help + "; or as the first argument");
  app->parse_complete_callback([app, required, rig, positional, flag] {
    if (!positional->empty() && !flag->empty() && *positional != *flag)
      throw CLI::ValidationError(
          "--rig", fmt::format("the rig given twice: \"{}\" and --rig \"{}\" (give it once)",
                               *positional, *flag));
    *rig = positional->empty() ? *flag : *positional;
    if (required && rig->empty())
      throw CLI::RequiredError(fmt::format("a rig file (`{} RIG` or --rig RIG)", CommandPath(app)));
  });
  return rig;
}

CLI::Validator IntegerAtLeast(long long min) {
  return Check(fmt::format("INT>={}", min), [min](std::string& s) -> std::string {
    const auto v = ParseInteger(s);
    if (v && *v >= min) return "";
    return fmt::format("expected an integer >= {}, got \"{}\"", min, s);
  });
}

CLI::Validator NumberAtLeast(double min) {
  return Check(fmt::format("NUM>={}", min), [min](std::string& s) -> std::string {
    const auto v = ParseNumber(s);
    if (v && *v >= min) return "";
    return fmt::format("expected a number >= {}, got \"{}\"", min, s);
  });
}

CLI::Validator IntegerBetween(long long min, long long max) {
  return Check(fmt::format("INT in {}..{}", min, max), [min, max](std::string& s) -> std::string {
    const auto v = ParseInteger(s);
    if (v && *v >= min && *v <= max) return "";
    return fmt::format("expected an integer from {} to {}, got \"{}\"", min, max, s);
  });
}

CLI::Validator NumberBetween(double min, double max) {
  return Check(fmt::format("NUM in {}..{}", min, max), [min, max](std::string& s) -> std::string {
    const auto v = ParseNumber(s);
    if (v && *v >= min && *v <= max) return "";
    return fmt::format("expected a number from {} to {}, got \"{}\"", min, max, s);
  });
}

bool ParsePair(const std::string& s, char sep, int* a, int* b) {
  const size_t at = s.find(sep);
  if (at == std::string::npos) return false;
  try {
    size_t p1 = 0, p2 = 0;
    *a = std::stoi(s.substr(0, at), &p1);
    *b = std::stoi(s.substr(at + 1), &p2);
    return p1 == at && p2 == s.size() - at - 1;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace srf::cli
