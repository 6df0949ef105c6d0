// Seeded uniform PRNG (mulberry32): deterministic sampling for a given seed. It is not numpy's
// generator, so pages and Python agree in distribution; pass `uniforms` to
// window.jenkins.runDeterministic for draw-for-draw identical samples.
export function mulberry32(seed) {
  let a = seed >>> 0;
  return function next() {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}
