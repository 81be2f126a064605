// Step 7 of ringdetect: ring numbers along the arm (0 = base) that stay the same over frames.
// Rings are chained (greedy nearest neighbour from the outermost ring, 3-D centres when known);
// detections near a ring of the previous frames (tracks survive max_missed frames unseen) keep
// its number and id, the others are numbered along the chain from those, counting one number per
// missing ring where the step to the next ring is about twice the shortest step (3-D when
// known, else in the image, where foreshortening makes it a rougher rule). With no track
// to go by, the chain is numbered from the base end (base_side).
#pragma once

#include <functional>
#include <vector>

#include <opencv2/core.hpp>

namespace sf {
namespace ring {

enum class BaseSide { Auto = 0, Left, Right, Top, Bottom, Near, Far };

struct IdentityParams {
  BaseSide base_side = BaseSide::Auto; // Auto: the end that points at a nearer image border
  int max_missed = 50;                 // frames a lost ring is remembered
  double gate_px = 60.0;               // max image distance to match a track
  int expected = 0;                    // > 0: indices >= expected are left unnumbered (-1)
  int width = 0, height = 0;           // frame size, for the border rule
  // Optional green mask (mask pixel (i, j) = frame pixel (i*step, j*step)): a chain end whose
  // continuation shows green is not taken as the end of the arm (a ring there was not detected).
  const cv::Mat *green = nullptr;
  int green_step = 1;
  // Optional probe for base_side Auto: does the arm's tube continue beyond item `item`, in image
  // direction `away` from the chain (+1), end there (-1), or can the image not tell (0)? The
  // end where it continues is the base when the other end's does not; else the border rule.
  std::function<int(int item, const cv::Point2d &away)> tube_beyond;
};

struct IdentityItem {
  cv::Point2d px; // image position (projected centre or ellipse centre)
  bool has3d = false;
  cv::Vec3d center;
  double size_px = 0; // apparent size, for the Near/Far rule without 3-D
  // outputs
  int index = -1;
  unsigned track_id = 0;
  int chain_pos = -1;
};

class RingIdentity {
public:
  void reset();
  // Numbers items in place and updates the tracks.
  void assign(std::vector<IdentityItem> &items, const IdentityParams &p);
  // Normal of the track with this index in the previous frame (false if none).
  bool previousNormal(unsigned track_id, cv::Vec3d &n) const;
  void setNormal(unsigned track_id, const cv::Vec3d &n);
  // Accumulated evidence (sum of log cost ratios, decaying) against the track's ambiguity
  // branch; 0 for an unknown track.
  double branchEvidence(unsigned track_id) const;
  void setBranchEvidence(unsigned track_id, double e);

private:
  struct Track {
    unsigned id;
    int index;
    cv::Point2d px;
    cv::Point2d vel{0, 0};      // image motion per frame
    double neighbour_px = 1e18; // image distance to the nearest other ring when last seen
    bool has_normal = false;
    cv::Vec3d normal;
    int missed = 0;
    double branch_evidence = 0;
  };
  std::vector<Track> tracks_;
  double spacing3d_ = 0; // mm between neighbouring rings, learnt from numbered frames
  unsigned next_id_ = 1;
};

// Chain order (indices into items) of the points, greedy nearest neighbour from the point
// farthest from the centroid.
std::vector<int> chainOrder(const std::vector<IdentityItem> &items);

} // namespace ring
} // namespace sf
