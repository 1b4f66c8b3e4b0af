#pragma once
// Silhouettes of the object per view, from the difference to the background
// plate, over every lamp of the view.
//
// The plate (background/<cam>/sSSS.exr) shows the empty table with every lamp on, so under a
// single lamp the background is at most as bright as the plate, while a shadow the object casts
// on the table makes it darker, never brighter, and keeps its chromaticity. A pixel is therefore
// object when, under at least one lamp l, it is clearly brighter than the plate,
//
//   Y_l > (1 + brighter) Y_B + floor,                  (Y: mean of R, G, B)
//
// or when its chromaticity differs from the plate's while it is lit,
//
//   |c_l - c_B|_1 > chroma  and  Y_l > 0.25 Y_B + floor,   c = (R, G, B) / (R + G + B).
//
// or when no lamp lights it while the plate there is not black,
//
//   max_l Y_l < dark Y_B  and  Y_B > floor
//
// (a table pixel is lit by some lamp of the arm: the brightest single lamp gives a good part of
// the plate's all-lamps value; a part of the object no lamp reaches is black in every image).
// Combining the lamps makes dark object regions under some lamps object as long as one lamp
// lights them; shadows on the table, which move with the lamp, pass none of the tests. The raw mask
// is then cleaned: a closing of radius `close` fills pinholes, components smaller than
// `min_area` pixels go, and of the rest only components of at least `keep` times the largest
// one's area stay (an unconnected speck of dust is not the object). The test is deliberately
// generous at the edge (mixed pixels count as object from a few percent coverage on): carving
// must never cut the object, and a hull a fraction of a pixel too large costs little.
//
// Glass (and any object that does not stand out from the backdrop under the lamps) needs the
// backlight: where the capture took the object against it (hdr/<cam>/sSSS_backlit.exr, the
// acquire option backlit_silhouettes) and the empty table against it (the backlit plate
// background/<cam>/sSSS_backlit.exr), a pixel is also object when the two differ,
//
//   |Y_o - Y_P| > backlit Y_P  and  Y_P > floor,
//
// since an object between the camera and the plate absorbs, reflects or bends some of the
// plate's light: glass passes about (1 - F)^2 = 92 % of it in its middle, and near its rim, where
// the rays refract away from the plate, it is dark.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/image.h"

namespace srf::build {

struct SilhouetteOptions {
  double sil_brighter = 0.5;  // relative margin above the plate
  double sil_floor = 0.002;   // absolute margin, linear radiance
  double sil_chroma = 0.2;    // L1 chromaticity distance
  double sil_dark = 0.05;     // never lit: brightest lamp below this fraction of the plate
  int sil_close = 1;          // closing radius in pixels (0: none)
  int sil_min_area = 8;       // smallest component kept, pixels
  double sil_keep = 0.01;     // components below this fraction of the largest are removed
  double sil_backlit = 0.03;  // against the backlight: relative difference from the plate
  template <typename V>
  void Visit(V&& v) {
    v("sil_brighter", sil_brighter, "silhouette: relative margin above the background plate");
    v("sil_floor", sil_floor, "silhouette: absolute margin above the plate (linear radiance)");
    v("sil_chroma", sil_chroma, "silhouette: chromaticity distance that marks the object");
    v("sil_dark", sil_dark,
      "silhouette: object where every lamp leaves it below this fraction of the plate");
    v("sil_close", sil_close, "silhouette: closing radius in pixels (0: none)");
    v("sil_min_area", sil_min_area, "silhouette: smallest component kept, pixels");
    v("sil_keep", sil_keep, "silhouette: keep components of at least this fraction of the largest");
    v("sil_backlit", sil_backlit,
      "silhouette: with backlit captures, object where they differ from the backlit plate by "
      "more than this fraction");
  }
  std::string Check() const;
};

// Accumulates one view's lamps one at a time (a doll-scale view has 60 images of 1.4 Mpixel;
// only the plate and one byte per pixel are held).
class SilhouetteBuilder {
 public:
  SilhouetteBuilder(const Image& background, const SilhouetteOptions& options);
  // One lamp's image of the view (RGB, the plate's size; InputError naming `file` otherwise).
  void AddLamp(const Image& image, const std::string& file);
  // The view against the backlight and the backlit plate (both RGB, the plate's size;
  // InputError naming `file` otherwise).
  void AddBacklit(const Image& object, const Image& plate, const std::string& file);
  // The cleaned mask: CV_8UC1, 255 inside.
  cv::Mat Finish() const;
  // The mean over the lamps added so far, tone mapped (8-bit BGR) and shrunk to at most
  // max_side pixels on a side: the contact sheet's thumbnail.
  cv::Mat Preview(int max_side) const;
  // The raw (uncleaned) decision.
  cv::Mat Raw() const;

 private:
  const Image& background_;
  SilhouetteOptions options_;
  cv::Mat raw_;
  Image sum_;
  std::vector<float> max_y_;  // brightest lamp per pixel
  int lamps_ = 0;
};

// Cleans a raw 0/255 mask as described above.
cv::Mat CleanMask(const cv::Mat& raw, const SilhouetteOptions& options);

// The contact sheet (hull/masks.png): one thumbnail per view, `columns` per row in view order,
// each the view's preview (8-bit BGR, any size) with the outside of its mask dimmed and the
// mask's edge in red, scaled so that the sheet is at most 4096 pixels on a side.
cv::Mat ContactSheet(const std::vector<cv::Mat>& previews, const std::vector<cv::Mat>& masks,
                     int columns);
// The longest side of a preview worth keeping for that sheet of `views` images of width x height:
// max_side, or less where the sheet would pass 4096 pixels (at the paper's 432 views, 76 of
// 128), so that the previews held for it do not grow with the views.
int ContactSheetPreviewSide(int views, int columns, int width, int height, int max_side = 128);

}  // namespace srf::build
