/* The locator (rigid marker body) design rules of the design document's Table 8.1, checked for
 * one locator definition: marker count, marker diameter, distances between marker centres,
 * distances between the segments joining markers, collinearity and coplanarity. */
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace sf {
namespace tf {

struct LocatorDefinition {
  std::string name;
  double marker_diameter_mm = 10.0;
  std::vector<Eigen::Vector3d> markers; /* marker centres (mm, in the locator frame) */
};

struct LocatorIssue {
  bool error; /* true: violates a minimum requirement; false: misses a recommendation */
  std::string message;
};

/* Table 8.1 constants. */
constexpr int kLocatorMinMarkers = 3, kLocatorRecommendedMarkers = 4;
constexpr double kMarkerMinDiameterMm = 10.0, kMarkerMaxDiameterMm = 12.0;
/* Points closer to a line / plane than this (mm, RMS) count as collinear / coplanar. */
constexpr double kLocatorFlatnessMm = 1.0;

std::vector<LocatorIssue> checkLocatorGeometry(const LocatorDefinition &loc);
/* Minimum distance between segments [a0,a1] and [b0,b1]. */
double segmentDistance(const Eigen::Vector3d &a0, const Eigen::Vector3d &a1,
                       const Eigen::Vector3d &b0, const Eigen::Vector3d &b1);

} // namespace tf
} // namespace sf
