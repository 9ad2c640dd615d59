// A gtest fixture whose suite runs with a headless EGL context current (the render tests').
#pragma once

#include <gtest/gtest.h>

#include <memory>

#include "toonfem/render/gl_context.hpp"

namespace toonfem::test {

class HeadlessTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto c = render::HeadlessContext::create();
    ASSERT_TRUE(c) << c.error().message() << " (scripts/setup.sh installs Mesa's EGL)";
    context() = std::move(*c);
  }
  static void TearDownTestSuite() { context().reset(); }
  /// Current again for each test (a RunOutput in an earlier test made its own current).
  void SetUp() override {
    if (context()) context()->make_current();
  }

 private:
  static std::unique_ptr<render::HeadlessContext>& context() {
    static std::unique_ptr<render::HeadlessContext> c;
    return c;
  }
};

}  // namespace toonfem::test
