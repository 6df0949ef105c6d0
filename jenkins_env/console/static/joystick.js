// Virtual joystick (mouse and touch through pointer events) plus the first connected gamepad.
// `read()` returns the deflection in the unit disc, +x right and +y up.

const GAMEPAD_DEADZONE = 0.08;

export class Joystick {
  constructor(base, knob, onChange) {
    this.base = base;
    this.knob = knob;
    this.onChange = onChange;
    this.pointer = [0, 0];
    this.dragging = null;
    base.addEventListener("pointerdown", (e) => this.#start(e));
    base.addEventListener("pointermove", (e) => this.#move(e));
    for (const type of ["pointerup", "pointercancel", "lostpointercapture"]) {
      base.addEventListener(type, (e) => this.#end(e));
    }
  }

  #start(e) {
    this.dragging = e.pointerId;
    this.base.setPointerCapture?.(e.pointerId);
    this.#move(e);
    e.preventDefault();
  }

  #move(e) {
    if (this.dragging !== e.pointerId) return;
    const rect = this.base.getBoundingClientRect();
    const radius = rect.width / 2;
    let x = (e.clientX - rect.left - radius) / radius;
    let y = -(e.clientY - rect.top - radius) / radius;
    const norm = Math.hypot(x, y);
    if (norm > 1) {
      x /= norm;
      y /= norm;
    }
    this.pointer = [x, y];
    this.#draw(this.pointer);
  }

  #end(e) {
    if (this.dragging !== e.pointerId) return;
    this.dragging = null;
    this.pointer = [0, 0];
    this.#draw(this.pointer);
  }

  #draw([x, y]) {
    const rect = this.base.getBoundingClientRect();
    const travel = (rect.width - this.knob.offsetWidth) / 2;
    this.knob.style.transform = `translate(${x * travel}px, ${-y * travel}px)`;
    this.onChange?.();
  }

  // The gamepad's left stick wins while it is deflected beyond the dead zone.
  read() {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    for (const pad of pads) {
      if (!pad || pad.axes.length < 2) continue;
      const x = pad.axes[0];
      const y = -pad.axes[1];
      const norm = Math.hypot(x, y);
      if (norm > GAMEPAD_DEADZONE) {
        const v = norm > 1 ? [x / norm, y / norm] : [x, y];
        this.#draw(v);
        return v;
      }
      break;
    }
    return this.pointer;
  }
}
