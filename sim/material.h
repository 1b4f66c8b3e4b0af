#pragma once
// Spatially varying BRDFs of the simulated objects, evaluated in a local surface
// frame: x along the tangent t, y = n x t, z along the normal n. Directions wi (to the light) and
// wo (to the viewer) are unit vectors in that frame; EvalBrdf returns f(wi, wo) per RGB channel,
// without the cosine. Reflected radiance is L = f * E with irradiance E = I cos(theta_i) / d^2.
//
// A material is a Lambert term plus at most one glossy lobe:
//   Lambert      f_d = rho_d / pi                              (rho_d from a texture)
//   Blinn-Phong  f_s = k_s (e + 2)(e + 4) / (8 pi (2^(-e/2) + e)) cos^e(theta_h)
//                (the normalisation that makes the albedo at normal incidence exactly k_s;
//                F. Giesen, "The Blinn-Phong normalization zoo", 2009; lower elsewhere)
//   Ward         f_s = k_s / (4 pi a_x a_y sqrt(cos_i cos_o))
//                      * exp(-((h.x / a_x)^2 + (h.y / a_y)^2) / (h.z)^2)   (Ward 1992, eq. 5a)
//                isotropic when a_x = a_y; the tangent t sets the direction of a_x.
// Energy conservation: every channel of rho_d plus k_s is at most 1 (checked when a scene is
// parsed) and Ward's roughness at most 0.5, where its albedo stays below k_s + a few percent.
//
// Two materials let light through (the paper's Fig. 14 and what no surface model captures):
//   translucent  a thin diffusing sheet: besides the Lambert reflection rho_d / pi on the lit side,
//                diffuse transmission f_t = rho_t / pi when wi and wo lie on opposite sides of the
//                surface (rho_d + rho_t + k_s at most 1 per channel). The sheet's own thickness is
//                the scattering medium, so a shadow ray from the sheet passes through its own part;
//                every other part's shadow rays are blocked by it (the light it transmits is
//                diffused, not a straight path).
//   dielectric   a smooth interface of index of refraction `ior` (glass 1.5, water 1.33): no
//                diffuse or glossy lobe, only the delta reflection and refraction with the exact
//                unpolarised Fresnel factor, and Beer-Lambert absorption exp(-sigma_a d) along the
//                path inside (sigma_a per channel, per metre). The tracer follows its specular
//                chains (sim/tracer.h says how far).

#include <string>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace srf::sim {

enum class TextureKind { kConstant, kChecker, kStripes, kWood, kImage };
// How an image texture's (u, v) come from the point in the part's frame.
enum class TextureMapping { kPlanar, kCylindrical, kSpherical };

// An albedo field over the part's own frame, so it moves with the part (and with a warp: it is
// always evaluated at the undeformed point p0).
struct Texture {
  TextureKind kind = TextureKind::kConstant;
  Eigen::Vector3f a{0.5f, 0.5f, 0.5f};  // constant colour, or the first colour of a pattern
  Eigen::Vector3f b{0.2f, 0.2f, 0.2f};  // the second colour of a pattern
  double scale_m = 0.01;                // pattern period (checker cell, stripe, ring spacing)
  TextureMapping mapping = TextureMapping::kCylindrical;
  cv::Mat image;  // kImage: CV_32FC3 linear RGB, at least 1x1

  Eigen::Vector3f Eval(const Eigen::Vector3d& p_in_part) const;
  // Largest channel value the texture can return (for the energy check).
  float MaxValue() const;
};

enum class LobeModel { kNone, kBlinnPhong, kWard };
// Where the anisotropy's tangent comes from: a fixed axis of the part projected onto the tangent
// plane, or the direction around the part's z axis (z x p), e.g. along a ribbon.
enum class TangentKind { kAxis, kCircumferential };

struct Material {
  std::string name;
  Texture diffuse;
  LobeModel lobe = LobeModel::kNone;
  Eigen::Vector3f ks = Eigen::Vector3f::Zero();
  double exponent = 32;  // Blinn-Phong e
  double alpha_x = 0.2;  // Ward roughness along the tangent
  double alpha_y = 0.2;  // Ward roughness along n x t
  TangentKind tangent_kind = TangentKind::kAxis;
  Eigen::Vector3d tangent_axis = Eigen::Vector3d::UnitZ();  // in the part's frame
  // Translucent: diffuse transmission rho_t (zero: opaque).
  Eigen::Vector3f transmission = Eigen::Vector3f::Zero();
  // Dielectric when ior > 0 (then diffuse, lobe and transmission are unused).
  double ior = 0;
  Eigen::Vector3f absorption_per_m = Eigen::Vector3f::Zero();  // sigma_a inside a dielectric

  bool dielectric() const { return ior > 0; }
  bool translucent() const { return !dielectric() && transmission.maxCoeff() > 0; }

  // Empty when the parameters conserve energy and are in range, else what is wrong.
  std::string Check() const;
};

// f(wi, wo) for albedo rho_d (the texture's value at the point). Zero below the horizon, except
// a translucent material's transmission (wi below, wo above). Zero for a dielectric (its
// reflection and refraction are deltas, which the tracer follows instead).
Eigen::Vector3f EvalBrdf(const Material& m, const Eigen::Vector3f& rho_d, const Eigen::Vector3d& wi,
                         const Eigen::Vector3d& wo);

// Loads an image texture: 8-bit files are sRGB-decoded, 16-bit and float taken as linear.
// Throws InputError naming `where` when the file cannot be read.
cv::Mat LoadTextureImage(const std::string& file, const std::string& where);

// Unpolarised Fresnel reflectance of a smooth interface for light arriving at cos_i (> 0) from the
// side of index n1 onto index n2 (Born & Wolf, Principles of Optics, 1.5.2): the mean of
// r_s^2 and r_p^2; 1 under total internal reflection. *cos_t, when given, receives the cosine of
// the refracted ray (0 under total internal reflection).
double FresnelDielectric(double cos_i, double n1, double n2, double* cos_t = nullptr);

}  // namespace srf::sim
