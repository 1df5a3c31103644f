// The patch hierarchy: Embree's builder for the topology, double bounds of our own.
#include "hemicube/patch_bvh.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cstring>

#include "common/error.h"
#include "common/numeric.h"

namespace baker {
namespace {

// What the builder's callbacks allocate (in Embree's thread-local memory, freed with the BVH).
struct BuildNode {
  uint32_t leafCount;  // 0: an inner node with two children
  const BuildNode* child[2];
};
struct BuildLeaf {
  uint32_t leafCount;
  PatchId ids[1];  // leafCount of them (allocated to size)
};

void* createNode(RTCThreadLocalAllocator alloc, unsigned int, void*) {
  auto* n = static_cast<BuildNode*>(rtcThreadLocalAlloc(alloc, sizeof(BuildNode), 16));
  n->leafCount = 0;
  n->child[0] = n->child[1] = nullptr;
  return n;
}

void setChildren(void* node, void** children, unsigned int count, void*) {
  auto* n = static_cast<BuildNode*>(node);
  for (unsigned k = 0; k < 2; ++k)
    n->child[k] = k < count ? static_cast<const BuildNode*>(children[k]) : nullptr;
}

void setBounds(void*, const RTCBounds**, unsigned int, void*) {}  // recomputed in double

void* createLeaf(RTCThreadLocalAllocator alloc, const RTCBuildPrimitive* prims, size_t count,
                 void*) {
  const size_t bytes = sizeof(BuildLeaf) + (count > 0 ? count - 1 : 0) * sizeof(PatchId);
  auto* l = static_cast<BuildLeaf*>(rtcThreadLocalAlloc(alloc, bytes, 16));
  l->leafCount = uint32_t(count);
  for (size_t k = 0; k < count; ++k) l->ids[k] = prims[k].primID;
  return l;
}

}  // namespace

PatchBvh buildPatchBvh(const Patches& P, unsigned maxLeaf) {
  PatchBvh out;
  if (P.size() == 0) return out;
  // Each patch's box in double, and a float box around it for the builder.
  std::vector<glm::dvec3> lo(P.size(), glm::dvec3(1e300)), hi(P.size(), glm::dvec3(-1e300));
  std::vector<RTCBuildPrimitive> prims(P.size());
  for (PatchId j = 0; j < P.size(); ++j) {
    for (uint32_t q = P.pieceOffsets[j]; q < P.pieceOffsets[j + 1]; ++q)
      for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
        lo[j] = glm::min(lo[j], P.vertices[v]);
        hi[j] = glm::max(hi[j], P.vertices[v]);
      }
    RTCBuildPrimitive& b = prims[j];
    b.lower_x = float(lo[j].x), b.lower_y = float(lo[j].y), b.lower_z = float(lo[j].z);
    b.upper_x = float(hi[j].x), b.upper_y = float(hi[j].y), b.upper_z = float(hi[j].z);
    b.geomID = 0;
    b.primID = j;
  }
  RTCDevice device = rtcNewDevice("verbose=0");
  if (!device) throw ComputeError("", "Embree cannot create a device for the patch hierarchy");
  RTCBVH bvh = rtcNewBVH(device);
  RTCBuildArguments args = rtcDefaultBuildArguments();
  args.byteSize = sizeof(args);
  args.buildQuality = RTC_BUILD_QUALITY_MEDIUM;
  args.maxBranchingFactor = 2;
  args.maxDepth = 1024;
  args.sahBlockSize = 1;
  args.minLeafSize = 1;
  args.maxLeafSize = std::max(1u, maxLeaf);
  // Drawing a patch (transform, clip, raster) costs some ten times a node's cull test.
  args.traversalCost = 1.0f;
  args.intersectionCost = 10.0f;
  args.bvh = bvh;
  args.primitives = prims.data();
  args.primitiveCount = prims.size();
  args.primitiveArrayCapacity = prims.size();
  args.createNode = createNode;
  args.setNodeChildren = setChildren;
  args.setNodeBounds = setBounds;
  args.createLeaf = createLeaf;
  const auto* root = static_cast<const BuildNode*>(rtcBuildBVH(&args));
  if (!root) {
    rtcReleaseBVH(bvh);
    rtcReleaseDevice(device);
    throw ComputeError("", "Embree could not build the patch hierarchy");
  }

  // Flatten depth-first (a node's children get indices after it); bounds bottom-up after.
  std::vector<glm::dvec3> nodeLo, nodeHi;
  struct Pending {
    const BuildNode* n;
    uint32_t slot;  // index of the node this one becomes
  };
  std::vector<Pending> stack{{root, 0}};
  auto addNode = [&]() {
    out.centre.emplace_back(0.0);
    out.radius.push_back(0.0);
    out.leaf.push_back(0);
    out.first.push_back(0);
    out.second.push_back(0);
    out.start.push_back(0);
    out.size.push_back(0);
    nodeLo.emplace_back(1e300);
    nodeHi.emplace_back(-1e300);
    return uint32_t(out.centre.size() - 1);
  };
  addNode();
  while (!stack.empty()) {
    const Pending p = stack.back();
    stack.pop_back();
    if (p.n->leafCount > 0) {
      const auto* l = reinterpret_cast<const BuildLeaf*>(p.n);
      out.leaf[p.slot] = 1;
      out.start[p.slot] = uint32_t(out.order.size());
      out.size[p.slot] = l->leafCount;
      for (uint32_t k = 0; k < l->leafCount; ++k) {
        const PatchId j = l->ids[k];
        out.order.push_back(j);
        nodeLo[p.slot] = glm::min(nodeLo[p.slot], lo[j]);
        nodeHi[p.slot] = glm::max(nodeHi[p.slot], hi[j]);
      }
      continue;
    }
    if (!p.n->child[0] || !p.n->child[1])
      throw InvariantError("Embree's binary builder made a node with one child");
    const uint32_t a = addNode(), b = addNode();
    out.first[p.slot] = a;
    out.second[p.slot] = b;
    stack.push_back({p.n->child[1], b});
    stack.push_back({p.n->child[0], a});
  }
  rtcReleaseBVH(bvh);
  rtcReleaseDevice(device);
  if (out.order.size() != P.size())
    throw InvariantError("the patch hierarchy holds " + std::to_string(out.order.size()) + " of " +
                         std::to_string(P.size()) + " patches");

  // Children have larger indices than their parent: one backward pass gives every box.
  for (size_t n = out.centre.size(); n-- > 0;) {
    if (!out.leaf[n]) {
      out.size[n] = out.size[out.first[n]] + out.size[out.second[n]];
      out.start[n] = out.start[out.first[n]];
      nodeLo[n] = glm::min(nodeLo[out.first[n]], nodeLo[out.second[n]]);
      nodeHi[n] = glm::max(nodeHi[out.first[n]], nodeHi[out.second[n]]);
    }
    out.centre[n] = 0.5 * (nodeLo[n] + nodeHi[n]);
    out.radius[n] = 0.5 * glm::length(nodeHi[n] - nodeLo[n]) * (1.0 + eps::kBoundingRadiusSlack);
  }
  out.axis.assign(out.centre.size(), 0);
  out.firstBelow.assign(out.centre.size(), 1);
  out.split.assign(out.centre.size(), 0.0);
  for (size_t n = 0; n < out.centre.size(); ++n) {
    if (out.leaf[n]) continue;
    const glm::dvec3 d = out.centre[out.second[n]] - out.centre[out.first[n]];
    const int k = std::abs(d.x) >= std::abs(d.y) && std::abs(d.x) >= std::abs(d.z)
                      ? 0
                      : (std::abs(d.y) >= std::abs(d.z) ? 1 : 2);
    out.axis[n] = uint8_t(k);
    out.firstBelow[n] = d[k] >= 0.0;
    out.split[n] = 0.5 * (out.centre[out.first[n]][k] + out.centre[out.second[n]][k]);
  }
  return out;
}

}  // namespace baker
