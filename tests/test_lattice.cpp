// Lattice tables: the isotropy a second-order LBM needs, and the bookkeeping the AA pattern relies on.
#include <gtest/gtest.h>
#include "fluid/lattice.hpp"

using namespace caisson;

template <class L>
void check_lattice() {
  double w0 = 0, wc[3] = {0, 0, 0}, wcc[3][3] = {}, w4xxyy = 0, w4xxxx = 0;
  for (int q = 0; q < L::Q; ++q) {
    int c[3] = {L::cx(q), L::cy(q), L::cz(q)};
    w0 += L::w(q);
    for (int a = 0; a < 3; ++a) {
      wc[a] += L::w(q) * c[a];
      for (int b = 0; b < 3; ++b) wcc[a][b] += L::w(q) * c[a] * c[b];
    }
    w4xxyy += L::w(q) * c[0] * c[0] * c[1] * c[1];
    w4xxxx += L::w(q) * c[0] * c[0] * c[0] * c[0];
    int o = L::opposite(q);
    EXPECT_EQ(L::cx(o), -c[0]);
    EXPECT_EQ(L::cy(o), -c[1]);
    EXPECT_EQ(L::cz(o), -c[2]);
    EXPECT_DOUBLE_EQ(L::w(o), L::w(q));
    for (int a = 0; a < 3; ++a) {
      int m = L::mirror(q, a);
      ASSERT_GE(m, 0);
      EXPECT_EQ(L::c(m, a), -L::c(q, a));
    }
  }
  EXPECT_NEAR(w0, 1.0, 1e-15);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(wc[a], 0.0, 1e-15);
    for (int b = 0; b < 3; ++b) EXPECT_NEAR(wcc[a][b], a == b ? 1.0 / 3 : 0.0, 1e-15);
  }
  EXPECT_NEAR(w4xxyy, 1.0 / 9, 1e-15);  // c_s^4
  EXPECT_NEAR(w4xxxx, 1.0 / 3, 1e-15);  // 3 c_s^4
}

TEST(Lattice, D3Q19Isotropy) { check_lattice<D3Q19>(); }
TEST(Lattice, D3Q27Isotropy) { check_lattice<D3Q27>(); }
TEST(Lattice, D3Q19IsPrefixOfD3Q27) {
  for (int q = 0; q < 19; ++q) {
    int s = D3Q27::cx(q) * D3Q27::cx(q) + D3Q27::cy(q) * D3Q27::cy(q) + D3Q27::cz(q) * D3Q27::cz(q);
    EXPECT_LE(s, 2);
  }
}
