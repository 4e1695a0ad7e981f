// model::ConfigureRuntime: the process-wide settings each main applies once.
#include "model/runtime.h"

#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include "model/test_scenes.h"

namespace hivt::model {
namespace {

using testing::ThreadCountRestorer;

TEST(RuntimeTest, SetsTheIntraOpThreads) {
  const ThreadCountRestorer restorer;
  ConfigureRuntime(3);
  EXPECT_EQ(at::get_num_threads(), 3);
}

TEST(RuntimeTest, ZeroIntraOpThreadsKeepLibtorchsCount) {
  const ThreadCountRestorer restorer;
  at::set_num_threads(2);
  ConfigureRuntime(0);
  EXPECT_EQ(at::get_num_threads(), 2);
}

}  // namespace
}  // namespace hivt::model
