#pragma once
/// The SMoE regression (Verhack et al., "Steered Mixture-of-Experts for Light Field Images and
/// Video: Representation and Coding", IEEE Transactions on Multimedia, 2020: the gates and
/// experts of a Gaussian mixture over (position, direction, colour); PIPELINE.md "Background"),
/// precomputed for evaluation at many points.
///
///   gate    g_k(u) = pi_k N(u; mu_u,k, S_uu,k) / sum_j pi_j N(u; mu_u,j, S_uu,j)
///   expert  m_k(u) = mu_c,k + S_cu,k S_uu,k^-1 (u - mu_u,k), clamped to [0, 1] per channel
///   colour  c(u)   = sum_k g_k(u) m_k(u)
/// Gates are computed in the log domain with the largest log weight subtracted (log-sum-exp),
/// so they never overflow and never divide by zero, also far from every kernel. Clamping each
/// expert (not only the sum) keeps a linear expert from extrapolating far outside its kernel,
/// and it bounds |m_k - c| <= 1, which the safe culling below relies on.
///
/// Per kernel, PrepareObject precomputes: P = L^-1 where L L^T = S_uu is the
/// Cholesky factor (so the squared Mahalanobis distance is |P (u - mu_u)|^2), the log
/// normaliser log pi - 3 log 2pi - log det L, the gain S_cu S_uu^-1 (3x6) and offset. Because P
/// is lower triangular with x before d, z = P e splits into z_x = z[0,3), the Mahalanobis
/// vector of the position marginal, and z_d = z[3,6), that of the direction given the
/// position: |z|^2 = |z_x|^2 + |z_d|^2.
///
/// Culling (RegressionParams::cull), for a group of points of one object:
///   kObject  every kernel of the object (the exact reference);
///   kBvh     first the kernels whose truncated position extent (extentRadius standard
///            deviations along each axis) overlaps the group's position box, except those whose
///            6-D interval bound (LeafLogWeightBounds) over the group's 6-D box is more than
///            firstPassRadius^2 / 2 nats below the largest of these bounds: these are deferred
///            to the candidates below. Let W_min be a floor of the total weights this first pass
///            finds at the group's points (the smallest of their lower bounds, but at least the
///            median of 15 of them minus 6 nats; any floor is safe, see below). A second BVH
///            traversal skips a node only when an upper bound on the summed gate weight of all
///            its kernels (KernelBvh's bound, both position and direction) is below
///            colorTolerance * W_min / (2 leafCount), so skipped nodes sum to at most
///            colorTolerance * W_min / 2 (subtrees of up to 64 leaves are tested leaf by leaf in
///            one vectorised pass instead of being descended: a leaf's bound is at most its
///            ancestors', and leaves add kernel_bvh.h's whitened position bound, which follows
///            the flat kernels of surfaces). The kernels of the leaves it reaches that the
///            first pass did not evaluate, and the deferred ones, are candidates with their own bound
///            (LeafLogWeightBounds: an interval bound through each kernel's whitening); those
///            16 nats below their share are counted as e^-16 of it each and skipped, the others
///            are skipped smallest bounds first (by half-nat bins of the bound) while their summed
///            bounds fit in what the nodes left of colorTolerance * W_min; everything else is
///            evaluated, except that a kernel whose log weights at all 16 points of a block are
///            more than log(16 K / colorTolerance) nats below the points' running maxima may skip
///            its expert there (blocks are tested where the block before skipped some, and every
///            fourth block; K kernels of the object; each such kernel is below
///            colorTolerance / (16 K) of the point's total W_i, so together below
///            colorTolerance / 16 of it). The budgets above are 15/16 of colorTolerance *
///            W_min, so at a point with W_incl >= W_min the skipped weight S is at most
///            colorTolerance * W_incl.
///            Skipping kernels of total weight S changes the colour by at most
///              |c_all - c_incl| = |sum_S w (m - c_incl)| / (W_incl + S) <= S / W_incl
///            per channel (|m - c_incl| <= 1 with clamped experts), so with S <= tolerance *
///            W_incl every channel moves by at most colorTolerance (default half an 8-bit
///            step: the 8-bit output then differs by at most 1 from kObject). Points whose final
///            W_incl is too small for the skipped bound (far from every found kernel) are
///            evaluated against all kernels of the object instead (RegressionStats::exact).
///   kNone    the classic global SMoE: every kernel of every object, gates normalised over all
///            of them, each object's priors scaled by its share of the training samples
///            (EvaluateGlobal).
///
/// Graceful degradation (the "treat under-observed surface as Lambertian" idea of the 2020
/// thesis, sec. 6): let D(u) = sum_k gx_k(x) exp(-|z_d,k|^2 / 2), with gx the gates of
/// the position marginals; D is 1 when u's direction sits at the centre of every nearby kernel
/// and tiny when it is far out in direction for all of them (a direction no camera saw). The
/// colour blends from c(u) to the direction-marginalised colour
///   c_x(x) = sum_k gx_k(x) (mu_c,k + S_cx,k S_xx,k^-1 (x - mu_x,k))
/// with weight a = clamp((lambertianStart^2 + 2 log D) / (lambertianStart^2 - lambertianFull^2),
/// 0, 1), i.e. a = 0 while some kernel is within lambertianStart conditional standard
/// deviations in direction and a = 1 once all are beyond lambertianFull. The residual layer
/// blends to its neutral colour (no correction) instead (ResidualParams).
///
/// Layers (kernel.h): the colour of a point u = (x, d) of object o with proxy normal n is
///   c = clamp(base_o(x, d) + 2 residual_o(x, r) - 1, 0, 1),   r = 2 (n.d) n - d,
/// each layer being the regression above over its own kernels (its own cull, Lambertian
/// fallback and culling tolerance), so a residual kernel that is wide in position and narrow in
/// r carries a reflection or highlight across a curved surface, where the base layer, local in
/// position, would need a view close to the novel one (the reflected-direction
/// parameterisation of Wood et al. 2000, "Surface light fields for 3D photography", sec. 5.2,
/// and Verbin et al. 2022, Ref-NeRF, sec. 3; the base and residual split follows Wood et al.'s
/// median removal, sec. 5.3). An object without residual kernels has c = base_o(x, d). The
/// residual layer is culled within residualTolerance; its value counts twice, so with the
/// defaults the two culls together move a colour by at most 0.5/255 + 2 x 0.2/255 < 1/255 and
/// the 8-bit result still differs from kObject's by at most 1.
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "smoe/model/kernel.h"
#include "smoe/model/kernel_bvh.h"

namespace smoe {

enum class CullMode { kBvh, kObject, kNone };
/// "bvh" | "object" | "none"; throws smoe::Error on anything else.
CullMode ParseCullMode(const std::string& s);
std::string CullModeName(CullMode m);

struct RegressionParams {
  CullMode cull = CullMode::kBvh;
  double extentRadius = 2.0;          ///< First-pass truncated extent, in standard deviations.
  double firstPassRadius = 3.5;       ///< First pass defers kernels r^2 / 2 nats below the best bound.
  double colorTolerance = 0.5 / 255;  ///< Largest colour change culling may cause (kBvh).
  double residualTolerance = 0.2 / 255;  ///< The same for the residual layer (its value counts twice).
  bool lambertianFallback = true;     ///< Direction-marginalised colour for unseen directions.
  double lambertianStart = 3.0;       ///< Direction Mahalanobis radius where blending starts...
  double lambertianFull = 4.0;        ///< ...and where the colour is fully direction-marginalised.
  /// Unseen directions blend to `neutralColour` instead of the direction-marginalised colour (the
  /// residual layer: no correction where no kernel saw the reflected direction), which spares the
  /// fallback's second pass over the kernels.
  bool lambertianToNeutral = false;
  Vec3f neutralColour = Vec3f::Constant(0.5f);

  void Validate() const;  ///< Throws smoe::Error naming the parameter.
};

/// One kernel, ready to evaluate (float: rendering precision; 64 floats, one cache line pair).
struct KernelEval {
  float mu[6];
  float P[21];      ///< L^-1 packed by rows: row r holds r + 1 entries starting at r (r + 1) / 2.
  float logNorm;    ///< log pi - 3 log 2pi - log det L.
  float logNormX;   ///< log pi - 1.5 log 2pi - log det L_xx (position marginal).
  float W[18];      ///< Gain S_cu S_uu^-1, row-major 3x6.
  float b[3];       ///< mu_c - W mu_u.
  float Wx[9];      ///< Direction-marginalised gain S_cx S_xx^-1, row-major 3x3.
  float bx[3];      ///< mu_c - Wx mu_x.
  float expNegC;    ///< exp(logNormX - logNorm) (clamped to e^+-80): turns 6-D weights into D's terms.
  float pad;
};
static_assert(sizeof(KernelEval) == 64 * sizeof(float), "KernelEval is 64 floats");

struct PreparedObject {
  std::vector<KernelEval> kernels;  ///< In BVH order.
  /// Per BVH leaf (index KernelBvhNode::leafBegin of the leaf node, depth-first order): the
  /// culling data of its kernels, lane l for kernel first + l (lanes past count are zero), each
  /// leaf contiguous (992 bytes) so that LeafLogWeightBounds reads it as one sequential block.
  struct alignas(32) LeafBounds {
    float mu[6][KernelBvh::kLeafSize];   ///< Position and direction means.
    float P[21][KernelBvh::kLeafSize];   ///< L^-1 packed by rows, as KernelEval::P.
    float invVarX[KernelBvh::kLeafSize], invVarD[KernelBvh::kLeafSize];  ///< 1 / largest eigenvalue of Sigma_xx, Sigma_dd.
    float logPeak[KernelBvh::kLeafSize], logPeakX[KernelBvh::kLeafSize];
  };
  std::vector<LeafBounds> bounds;
  std::vector<int> order;           ///< kernels[i] is the object's kernel order[i].
  KernelBvh bvh;
  double logShare = 0.0;            ///< log(object samples / all samples) (kNone).
};

struct PreparedModel {
  std::vector<PreparedObject> objects;   ///< Base layer, by object ID.
  std::vector<PreparedObject> residual;  ///< Residual layer, by object ID (an object without kernels: none).
  RegressionParams params;
  bool HasResidual() const;              ///< Some object has residual kernels (rendering needs normals).
};

/// Precomputes one object's kernels; throws smoe::Error("<context>: kernel <i>: ...") when a
/// covariance (or its input block) is not positive definite or a value is not finite.
PreparedObject PrepareObject(const std::vector<Kernel>& kernels, const RegressionParams& params,
                             const std::string& context = "object");
/// Prepares every object (in parallel); logShare from ModelObject::samples.
PreparedModel PrepareModel(const Model& model, const RegressionParams& params);

struct RegressionStats {
  int64_t points = 0;             ///< Points evaluated.
  int64_t kernelEvals = 0;        ///< Kernel-point evaluations.
  int64_t exactPoints = 0;        ///< Points that needed every kernel of the object (kBvh).
  static constexpr int kBlockPoints = 16;  ///< Points per block of the evaluation.
  /// Kernel-block pairs (a kernel at a block of kBlockPoints points) whose log weights were
  /// computed but found negligible at every point, so their experts were not (kBvh; counted in
  /// kernelEvals).
  int64_t negligibleBlocks = 0;
  int64_t lambertianPoints = 0;   ///< Points with a blend weight a > 0.
  void Add(const RegressionStats& o);
};

/// Points in structure-of-arrays form: coordinate j of point i is u[j * stride + i], j < 6.
struct PointsSoA {
  const float* u = nullptr;
  int n = 0;
  int stride = 0;
};

/// Upper bounds on the log gate weight log pi_k + log N(u; mu_k, Sigma_k) (b) and on its
/// position marginal (bx) of the kernels of one BVH leaf (lane l: the leaf's kernel l; lanes past
/// its count are padding, their values meaningless), for every u in the box with centre c and
/// half extents h (6 values each). Used by the bvh cull's per-kernel test; the derivation is at
/// the definition. When the cheap isotropic bounds of every lane are already below `enough` (b)
/// and `enoughX` (bx), those are returned instead of the tighter interval bounds (still upper
/// bounds; the caller needs no better) and the function returns true (every lane, padding
/// included, is then below both thresholds).
bool LeafLogWeightBounds(const PreparedObject::LeafBounds& leaf, const float* c, const float* h, float* b, float* bx,
                         float enough = -std::numeric_limits<float>::infinity(),
                         float enoughX = -std::numeric_limits<float>::infinity());

/// The working memory of the evaluations below, grown on first use and reused by later calls so
/// that evaluating a group allocates nothing once it has grown: a loop over groups keeps one per
/// thread (ThreadLocal<RegressionScratch>). Used by one call at a time; results never depend on
/// what it was used for before. Empty until first used.
class RegressionScratch {
 public:
  struct Impl;  ///< Defined and used by regression.cpp only.
  RegressionScratch();
  ~RegressionScratch();
  RegressionScratch(RegressionScratch&&) noexcept;
  RegressionScratch& operator=(RegressionScratch&&) noexcept;
  Impl& impl();

 private:
  std::unique_ptr<Impl> impl_;
};

/// Evaluates the regression of one object at a group of points (best when they are close
/// together, e.g. the pixels of a tile that hit the object); writes rgb[3 i + c] in [0, 1].
/// An object without kernels gives `fallback`. Thread safe with one scratch per thread; without
/// one (null) the call allocates its own.
void EvaluateObject(const PreparedObject& obj, const PointsSoA& pts, const RegressionParams& params,
                    const Vec3f& fallback, float* rgb, RegressionStats* stats = nullptr,
                    RegressionScratch* scratch = nullptr);
/// One point (convenience for tests and the fitter).
Vec3f EvaluateObjectAt(const PreparedObject& obj, const Vec6f& u, const RegressionParams& params,
                       const Vec3f& fallback = Vec3f::Zero(), RegressionStats* stats = nullptr);
/// The global SMoE (kNone): all kernels of all objects (of one layer), priors scaled by logShare.
void EvaluateGlobal(const std::vector<PreparedObject>& objects, const PointsSoA& pts, const RegressionParams& params,
                    const Vec3f& fallback, float* rgb, RegressionStats* stats = nullptr,
                    RegressionScratch* scratch = nullptr);

/// The parameters the residual layer is evaluated with, from the base layer's: culled within
/// residualTolerance, and directions far from every residual kernel blending to no correction
/// (lambertianToNeutral) rather than to the direction-marginalised correction. Measured on the
/// 16k-kernel models of mixer_cycles and still-life (12 test views each): the same foreground
/// PSNR (26.01 / 32.84 dB) in 0.80 and 0.85 of the frame time. Without any fallback the residual
/// layer was faster still, but extrapolated highlights far from its kernels: on the tiny glossy
/// scene of tests/eval/fidelity_test.cpp it lost 0.9 dB.
RegressionParams ResidualParams(const RegressionParams& base);

/// The residual layer's input: u[0, 3) copied, u[3, 6) = 2 (n.d) n - d (unit), into out (6 x n,
/// SoA, stride n); normals as SoA, normal j of point i at normals[j * normalStride + i].
void ReflectDirections(const PointsSoA& pts, const float* normals, int normalStride, float* out);

/// EvaluateLayers' object for cull kNone: every object at once, as EvaluateGlobal.
constexpr int kEveryObject = -1;

/// Both layers (header comment "Layers") at a group of points of object `object` (kEveryObject
/// with cull kNone); normals as ReflectDirections takes them (may be
/// null when the model has no residual layer). Writes rgb[3 i + c] in [0, 1]. Scratch as
/// EvaluateObject's.
void EvaluateLayers(const PreparedModel& model, int object, const PointsSoA& pts, const float* normals, int normalStride,
                    const RegressionParams& params, const Vec3f& fallback, float* rgb, RegressionStats* stats = nullptr,
                    RegressionScratch* scratch = nullptr);

}  // namespace smoe
