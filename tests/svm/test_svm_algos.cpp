#include <gtest/gtest.h>
TEST(Svm, Builds) {}
