// Dilation of lightmap texels into the padding: the border (and holes of concave surfaces)
// carries the nearest lit values, so bilinear filtering across the edge of the covered area
// never blends in black.
#include "lightmap/steps.h"

namespace baker {

void dilateSurface(const SurfaceLightmap& m, const std::vector<uint8_t>& hidden, Lightmaps* outp) {
  Lightmaps& out = *outp;
  std::vector<uint8_t> filled(size_t(m.width) * m.height);
  for (size_t k = 0; k < filled.size(); ++k)
    filled[k] = out.coverage[m.firstTexel + k] > 0.0f && !hidden[m.firstTexel + k];
  std::vector<uint8_t> nextFilled;
  for (bool changed = true; changed;) {
    changed = false;
    nextFilled = filled;
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i) {
        const size_t idx = size_t(j) * m.width + i;
        if (filled[idx]) continue;
        glm::vec3 h(0.0f), b(0.0f);
        int n = 0;
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int ni = i + di, nj = j + dj;
            if (ni < 0 || nj < 0 || ni >= m.width || nj >= m.height) continue;
            const size_t nidx = size_t(nj) * m.width + ni;
            if (!filled[nidx]) continue;
            h += out.H[m.firstTexel + nidx];
            b += out.B[m.firstTexel + nidx];
            ++n;
          }
        if (!n) continue;
        out.H[m.firstTexel + idx] = h / float(n);
        out.B[m.firstTexel + idx] = b / float(n);
        nextFilled[idx] = 1;
        changed = true;
      }
    filled.swap(nextFilled);
  }
}

}  // namespace baker
