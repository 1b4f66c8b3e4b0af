#include "acquire/journal.h"

#include <unistd.h>

#include <fstream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"

namespace srf::acquire {
namespace {

fs::path TempPath(const char* name) {
  const fs::path p = fs::temp_directory_path() / fmt::format("srf_journal_{}_{}", ::getpid(), name);
  fs::remove(p);
  return p;
}

TEST(Journal, AppendsAndReadsBack) {
  const fs::path p = TempPath("a");
  {
    Journal j = Journal::Open(p);
    EXPECT_TRUE(j.lines().empty());
    j.Append({{"type", "header"}});
    j.Append({{"type", "unit"}, {"unit", 0}});
  }
  Journal j = Journal::Open(p);
  ASSERT_EQ(j.lines().size(), 2u);
  EXPECT_EQ(j.lines()[1]["unit"], 0);
  j.Append({{"type", "unit"}, {"unit", 1}});
  EXPECT_EQ(Journal::Open(p).lines().size(), 3u);
  fs::remove(p);
}

TEST(Journal, AnUnfinishedLastLineIsCutOff) {
  const fs::path p = TempPath("b");
  {
    std::ofstream f(p);
    f << "{\"type\":\"header\"}\n{\"type\":\"unit\",\"un";
  }
  {
    Journal j = Journal::Open(p);
    EXPECT_EQ(j.lines().size(), 1u);
    j.Append({{"type", "unit"}, {"unit", 0}});
  }
  EXPECT_EQ(ReadFile(p), "{\"type\":\"header\"}\n{\"type\":\"unit\",\"unit\":0}\n");
  fs::remove(p);
}

TEST(Journal, AMalformedLineIsAnInputError) {
  const fs::path p = TempPath("c");
  {
    std::ofstream f(p);
    f << "{\"type\":\"header\"}\nnot json\n";
  }
  EXPECT_THROW(Journal::Open(p), InputError);
  fs::remove(p);
}

}  // namespace
}  // namespace srf::acquire
