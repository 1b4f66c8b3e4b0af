#include "scan/layout.h"

#include <fmt/format.h>

namespace srf::layout {

std::string Response(const std::string& cam) { return fmt::format("{}/{}.json", kResponses, cam); }

std::string BackgroundStem(const std::string& cam, int step) {
  return fmt::format("{}/{}/s{:03}", kBackgrounds, cam, step);
}

std::string BacklitStem(const std::string& cam, int step) {
  return BackgroundStem(cam, step) + "_backlit";
}

std::string TargetStem(const std::string& cam, int step) {
  return fmt::format("{}/{}/s{:03}", kTargetImages, cam, step);
}

std::string SphereStem(const std::string& cam, int arm, int lamp) {
  return fmt::format("{}/{}/a{:02}_l{:02}", kSphereImages, cam, arm, lamp);
}

std::string HdrStem(const std::string& cam, int step, int arm, int lamp) {
  return fmt::format("{}/{}/s{:03}_a{:02}_l{:02}", kHdr, cam, step, arm, lamp);
}

std::string ObjectBacklitStem(const std::string& cam, int step) {
  return fmt::format("{}/{}/s{:03}_backlit", kHdr, cam, step);
}

std::string Exr(const std::string& stem) { return stem + ".exr"; }

std::string FlagsPng(const std::string& stem) { return stem + ".flags.png"; }

std::string RawFrame(const std::string& stem, int exposure) {
  return fmt::format("{}/{}_e{}.png", kRaw, stem, exposure);
}

std::string BackgroundImage(const std::string& cam, int step) {
  return Exr(BackgroundStem(cam, step));
}

std::string TargetImage(const std::string& cam, int step) { return Exr(TargetStem(cam, step)); }

std::string ObjectBacklitImage(const std::string& cam, int step) {
  return Exr(ObjectBacklitStem(cam, step));
}

std::string BacklitImage(const std::string& cam, int step) { return Exr(BacklitStem(cam, step)); }

std::string SphereImage(const std::string& cam, int arm, int lamp) {
  return Exr(SphereStem(cam, arm, lamp));
}

std::string HdrImage(const std::string& cam, int step, int arm, int lamp) {
  return Exr(HdrStem(cam, step, arm, lamp));
}

std::string Mask(const std::string& cam, int step) {
  return fmt::format("{}/{}/s{:03}.png", kMasks, cam, step);
}

std::string VisibilityMap(const std::string& cam, int step) {
  return fmt::format("{}/{}/s{:03}.exr", kVisibility, cam, step);
}

std::string ViewPartFile(int view) { return fmt::format("{}/v{:06}.srfv", kParts, view); }

std::string ShardMarkerFile(const Shard& shard) {
  return fmt::format("{}/shard-{}-of-{}.json", kParts, shard.index, shard.count);
}

std::string Listing(const std::string& stage) {
  return fmt::format("{}/{}.sha256", kListings, stage);
}

std::string RenderFrames(const std::string& anim) { return fmt::format("{}/{}", kRender, anim); }

std::string RenderVideo(const std::string& anim) { return RenderFrames(anim) + ".mp4"; }

std::string RenderSheet(const std::string& anim) {
  return RenderFrames(anim) + "_contact_sheet.png";
}

std::string TruthMask(const std::string& cam, int step) {
  return fmt::format("{}/masks/{}/s{:03}.png", kTruth, cam, step);
}

}  // namespace srf::layout
