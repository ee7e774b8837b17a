#version 450
#extension GL_GOOGLE_include_directive : require
// LSD radix sort, pass 2: stable scatter. An element's destination is its block's base for its
// digit (scanned counts) + the number of equal digits before it in the block, found with a
// digit-major scan of per-invocation digit counts, so equal keys keep their order.
#include "common.glsl"

layout(local_size_x = 256) in;
layout(std430, set = 0, binding = 0) readonly buffer KeysIn { uint keys_in[]; };
layout(std430, set = 0, binding = 1) readonly buffer ValsIn { uint vals_in[]; };
layout(std430, set = 0, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, set = 0, binding = 3) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, set = 0, binding = 4) writeonly buffer ValsOut { uint vals_out[]; };
layout(push_constant) uniform Push { uint n; uint shift; uint blocks; } pc;

// s_cnt[digit * kWg + invocation]: count, then exclusive prefix over the whole digit-major array.
shared uint s_cnt[kRadixDigits * kWg];

void main() {
  const uint t = gl_LocalInvocationID.x;
  const uint base = gl_WorkGroupID.x * kBlock + t * kItems;
  uint key[kItems];
  uint cnt[kRadixDigits];
  for (uint d = 0u; d < kRadixDigits; ++d) cnt[d] = 0u;
  for (uint k = 0u; k < kItems; ++k) {
    key[k] = base + k < pc.n ? keys_in[base + k] : 0u;
    if (base + k < pc.n) cnt[(key[k] >> pc.shift) & (kRadixDigits - 1u)] += 1u;
  }
  for (uint d = 0u; d < kRadixDigits; ++d) s_cnt[d * kWg + t] = cnt[d];
  barrier();
  // Invocation t scans entries [16t, 16t + 16) of the digit-major array.
  uint run = 0u;
  for (uint e = 0u; e < kRadixDigits; ++e) run += s_cnt[t * kRadixDigits + e];
  uint total;
  uint prefix = WorkgroupExclusiveScan(run, total);
  for (uint e = 0u; e < kRadixDigits; ++e) {
    const uint c = s_cnt[t * kRadixDigits + e];
    s_cnt[t * kRadixDigits + e] = prefix;
    prefix += c;
  }
  barrier();
  for (uint d = 0u; d < kRadixDigits; ++d) {
    // Equal digits in earlier invocations of this block.
    cnt[d] = offsets[d * pc.blocks + gl_WorkGroupID.x] + s_cnt[d * kWg + t] - s_cnt[d * kWg];
  }
  for (uint k = 0u; k < kItems; ++k) {
    if (base + k >= pc.n) break;
    const uint d = (key[k] >> pc.shift) & (kRadixDigits - 1u);
    keys_out[cnt[d]] = key[k];
    vals_out[cnt[d]] = vals_in[base + k];
    cnt[d] += 1u;
  }
}
