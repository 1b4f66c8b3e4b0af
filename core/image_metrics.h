#pragma once
// Accuracy of an image against a truth on the object's pixels (HDR: no fixed white): the mask of
// pixels wholly on the object, PSNR and SSIM over it. Used by `srf sim score` (pipeline/score.h),
// the render benchmark and the tests.

#include <cstdint>
#include <vector>

#include "core/image.h"

namespace srf {

// Pixels where the truth's alpha is at least min_alpha (1: wholly on the object, no edge pixels).
std::vector<uint8_t> ObjectMask(const Image& alpha, float min_alpha = 1.f);

// PSNR in dB over the masked pixels, all three channels, with the truth's largest masked value
// as the peak (HDR images have no fixed white). 200 for identical images.
// `peak` > 0 replaces the peak (to measure a region against the whole object's white).
double ObjectPsnr(const Image& test, const Image& truth, const std::vector<uint8_t>& mask,
                  double peak_override = 0);

// The truth's largest value over the masked pixels.
double MaskPeak(const Image& truth, const std::vector<uint8_t>& mask);

// SSIM (Wang et al. 2004: 11×11 Gaussian window, σ = 1.5, K1 = 0.01, K2 = 0.03) of each channel
// scaled by the peak of ObjectPsnr, averaged over the masked pixels and the channels.
double ObjectSsim(const Image& test, const Image& truth, const std::vector<uint8_t>& mask);

}  // namespace srf
