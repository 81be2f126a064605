/* A smooth backbone through the registered ring centres (centripetal Catmull-Rom spline, which
 * neither overshoots nor self-intersects for unevenly spaced points) and its agreement with the
 * arm's 3-D centre line from svmdetect. */
#pragma once

#include <Eigen/Core>

#include <vector>

namespace sf {
namespace fusion {

/* Samples the spline through points (ordered base to tip), `per_segment` samples per segment;
 * 2 points give the straight segment, fewer give nothing. */
void sampleBackbone(const std::vector<Eigen::Vector3d> &points, int per_segment,
                    std::vector<Eigen::Vector3d> *out);

/* Distance from p to the polyline (segments between consecutive samples). */
double distanceToPolyline(const Eigen::Vector3d &p, const std::vector<Eigen::Vector3d> &line);

/* RMS and maximum distance of the centre-line points to the backbone, counting only the points
 * whose closest backbone point is not an end point (the centre line may extend beyond the
 * rings). Returns the number of points used. */
int centerlineAgreement(const std::vector<Eigen::Vector3d> &centerline,
                        const std::vector<Eigen::Vector3d> &backbone, double *rms_mm,
                        double *max_mm);

} // namespace fusion
} // namespace sf
