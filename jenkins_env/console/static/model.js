// The exported encoder and decoder in onnxruntime-web, following the ONNX contract of
// docs/architecture.md. Velocities are hand m/s; counts are spikes per 20 ms bin.

const ENCODER_INPUTS = ["counts", "lookahead", "state"];
const ENCODER_OUTPUTS = ["logits", "next_state"];
const DECODER_INPUTS = ["window"];
const DECODER_OUTPUTS = ["velocity"];

export class ModelError extends Error {}

async function fetchOk(url, what) {
  let response;
  try {
    response = await fetch(url, { cache: "no-store" });
  } catch (err) {
    throw new ModelError(`could not fetch ${what} (${url}): ${err.message}`);
  }
  if (!response.ok) {
    throw new ModelError(`${what} is missing (${url} answered ${response.status})`);
  }
  return response;
}

async function loadCard(url, required) {
  const text = await (await fetchOk(url, url.split("/").pop())).text();
  let card;
  try {
    card = JSON.parse(text);
  } catch (err) {
    throw new ModelError(`${url} is not valid JSON: ${err.message}`);
  }
  const missing = required.filter((key) => !(key in card));
  if (missing.length) throw new ModelError(`${url} lacks the field(s) ${missing.join(", ")}`);
  return card;
}

async function loadSession(ort, url, inputs, outputs) {
  const bytes = new Uint8Array(await (await fetchOk(url, url.split("/").pop())).arrayBuffer());
  let session;
  try {
    session = await ort.InferenceSession.create(bytes, { executionProviders: ["wasm"] });
  } catch (err) {
    throw new ModelError(
      `${url} is not a usable ONNX model: ${err.message || err}\n` +
        "Re-export it with `jenkins export-onnx --out DIR` and start `jenkins console --models DIR`.",
    );
  }
  const lacks = (have, want) => want.filter((name) => !have.includes(name));
  const badIn = lacks(session.inputNames, inputs);
  const badOut = lacks(session.outputNames, outputs);
  if (badIn.length || badOut.length) {
    throw new ModelError(
      `${url} does not follow the console's contract: it has inputs [${session.inputNames}] ` +
        `and outputs [${session.outputNames}], expected inputs [${inputs}] and outputs [${outputs}]`,
    );
  }
  return session;
}

function checkPositiveInt(card, key, url) {
  const value = card[key];
  if (!Number.isInteger(value) || value <= 0) {
    throw new ModelError(`${url}: ${key} must be a positive integer, got ${JSON.stringify(value)}`);
  }
}

// Load and cross-check both models from `base` (a URL folder ending in "/").
export async function loadModels(ort, base) {
  const encUrl = `${base}encoder.json`;
  const decUrl = `${base}decoder.json`;
  const encCard = await loadCard(encUrl, [
    "n_units", "lookahead_bins", "bin_s", "count_classes", "state_shape",
  ]);
  const decCard = await loadCard(decUrl, ["n_units", "window_bins", "bin_s"]);
  for (const key of ["n_units", "lookahead_bins", "count_classes"]) checkPositiveInt(encCard, key, encUrl);
  for (const key of ["n_units", "window_bins"]) checkPositiveInt(decCard, key, decUrl);
  if (!Array.isArray(encCard.state_shape) || !encCard.state_shape.every((d) => Number.isInteger(d) && d >= 0)) {
    throw new ModelError(`${encUrl}: state_shape must be a list of non-negative integers`);
  }
  if (encCard.n_units !== decCard.n_units) {
    throw new ModelError(
      `the encoder makes ${encCard.n_units} units but the decoder reads ${decCard.n_units}; ` +
        "export both from matching checkpoints",
    );
  }
  if (Math.abs(encCard.bin_s - decCard.bin_s) > 1e-9) {
    throw new ModelError(`encoder bin_s ${encCard.bin_s} differs from decoder bin_s ${decCard.bin_s}`);
  }
  const encoder = await loadSession(ort, `${base}encoder.onnx`, ENCODER_INPUTS, ENCODER_OUTPUTS);
  const decoder = await loadSession(ort, `${base}decoder.onnx`, DECODER_INPUTS, DECODER_OUTPUTS);
  return { ort, encCard, decCard, encoder, decoder };
}

// Per-unit class probabilities softmax(logits / temperature), written into `probs`.
export function softmaxRows(logits, nUnits, nClasses, temperature, probs) {
  for (let u = 0; u < nUnits; u++) {
    const o = u * nClasses;
    let max = -Infinity;
    for (let k = 0; k < nClasses; k++) max = Math.max(max, logits[o + k] / temperature);
    let sum = 0;
    for (let k = 0; k < nClasses; k++) {
      const e = Math.exp(logits[o + k] / temperature - max);
      probs[o + k] = e;
      sum += e;
    }
    for (let k = 0; k < nClasses; k++) probs[o + k] /= sum;
  }
  return probs;
}

// One count per unit by inverse CDF: the first class whose cumulative probability exceeds u.
export function sampleCounts(probs, nUnits, nClasses, uniform, counts) {
  for (let u = 0; u < nUnits; u++) {
    const o = u * nClasses;
    const draw = uniform(u);
    let cdf = 0;
    let k = 0;
    for (; k < nClasses - 1; k++) {
      cdf += probs[o + k];
      if (draw < cdf) break;
    }
    counts[u] = k;
  }
  return counts;
}

// The streaming loop of one stream: encoder step, sampling, decoder over the last window.
export class Stream {
  constructor(models) {
    this.m = models;
    this.nUnits = models.encCard.n_units;
    this.nClasses = models.encCard.count_classes;
    this.lookaheadBins = models.encCard.lookahead_bins;
    this.windowBins = models.decCard.window_bins;
    this.probs = new Float64Array(this.nUnits * this.nClasses);
    this.reset();
  }

  reset() {
    const { ort, encCard } = this.m;
    const stateSize = encCard.state_shape.reduce((a, b) => a * b, 1);
    this.state = new ort.Tensor("float32", new Float32Array(stateSize), encCard.state_shape);
    this.prevCounts = new Float32Array(this.nUnits);
    this.window = new Float32Array(this.windowBins * this.nUnits); // oldest bin first
  }

  // Encoder step for hand velocity v = [vx, vy] m/s: the whole look-ahead is filled with v.
  // Returns the logits; the caller samples and then calls `commit(counts)`.
  async encode(v) {
    const { ort, encoder } = this.m;
    const lookahead = new Float32Array(this.lookaheadBins * 2);
    for (let i = 0; i < this.lookaheadBins; i++) {
      lookahead[2 * i] = v[0];
      lookahead[2 * i + 1] = v[1];
    }
    const out = await encoder.run({
      counts: new ort.Tensor("float32", this.prevCounts.slice(), [1, this.nUnits]),
      lookahead: new ort.Tensor("float32", lookahead, [1, this.lookaheadBins, 2]),
      state: this.state,
    });
    this.state = out.next_state;
    return out.logits.data;
  }

  // Feed this bin's counts back (encoder input next bin) and into the decoder window.
  commit(counts) {
    this.prevCounts.set(counts);
    this.window.copyWithin(0, this.nUnits);
    this.window.set(counts, (this.windowBins - 1) * this.nUnits);
  }

  async decode() {
    const { ort, decoder } = this.m;
    const out = await decoder.run({
      window: new ort.Tensor("float32", this.window.slice(), [1, this.windowBins, this.nUnits]),
    });
    return [out.velocity.data[0], out.velocity.data[1]];
  }
}
