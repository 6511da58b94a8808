/* The index formulas of abi.h evaluated on the device, for tests/skin/abi_test.cpp to compare with
 * the host's. Input per work-item: j, c, i, comps, joints, V, S, k (8 uints); output: 6 ulongs. */
#include "abi.h"

kernel void abi_check(global const uint* in, global ulong* out) {
  const size_t g = get_global_id(0);
  global const uint* a = in + g * 8;
  global ulong* o = out + g * 6;
  o[0] = cs_palette_index(a[0], a[1], a[2], a[3], a[4]);
  o[1] = cs_instance_stride(a[5], a[6]);
  o[2] = cs_output_index(CS_LAYOUT_INSTANCE_MAJOR, a[2], a[0], a[7], a[5], a[6]);
  o[3] = cs_output_index(CS_LAYOUT_VERTEX_MAJOR, a[2], a[0], a[7], a[5], a[6]);
  o[4] = cs_palette_stride(a[2]);
  o[5] = sizeof(cs_skin_params);
}
