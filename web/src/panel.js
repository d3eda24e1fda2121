// The floating panel: status, the latest iteration's row, the weight legend and the buttons.
// One canvas serves both the headset (a textured plane hit by controller rays) and the
// desktop page (the same canvas in the DOM, clicked with the mouse).
import * as THREE from 'three';

const W = 1024;
const H = 900;

export class Panel {
  constructor(buttons) {
    this.canvas = document.createElement('canvas');
    this.canvas.width = W;
    this.canvas.height = H;
    this.canvas.id = 'hg-panel';
    this.ctx = this.canvas.getContext('2d');
    this.texture = new THREE.CanvasTexture(this.canvas);
    this.texture.colorSpace = THREE.SRGBColorSpace;
    const aspect = H / W;
    this.mesh = new THREE.Mesh(
      new THREE.PlaneGeometry(0.6, 0.6 * aspect),
      new THREE.MeshBasicMaterial({ map: this.texture, transparent: true, opacity: 0.95 }),
    );
    this.mesh.name = 'panel';
    this.buttons = buttons; // [{key, label, row, col, span, action, active?}]
    this.lines = ['connecting…'];
    this.legend = null;
    this.terrains = [];
    this.colormap = [];
    this.dirty = true;
    this.canvas.addEventListener('click', (ev) => {
      const r = this.canvas.getBoundingClientRect();
      this.click(((ev.clientX - r.left) / r.width) * W, ((ev.clientY - r.top) / r.height) * H);
    });
  }

  rect(b) {
    const x = 20 + b.col * 166;
    const y = 420 + b.row * 80;
    return [x, y, 156 * (b.span || 1) + 10 * ((b.span || 1) - 1), 64];
  }

  /** The button under canvas pixel (x, y), or null. */
  buttonAt(x, y) {
    for (const b of this.buttons) {
      const [bx, by, bw, bh] = this.rect(b);
      if (x >= bx && x <= bx + bw && y >= by && y <= by + bh) return b;
    }
    return null;
  }

  click(x, y) {
    const b = this.buttonAt(x, y);
    if (b) {
      b.action();
      this.dirty = true;
      if (this.onClick) this.onClick(b);
    }
    return b;
  }

  /** A ray hit's uv on the panel plane → the button it presses. */
  clickUV(uv) {
    return this.click(uv.x * W, (1 - uv.y) * H);
  }

  pixelOf(key) {
    const b = this.buttons.find((x) => x.key === key);
    if (!b) return null;
    const [x, y, w, h] = this.rect(b);
    return [(x + w / 2) / W, 1 - (y + h / 2) / H];
  }

  draw() {
    if (!this.dirty) return;
    this.dirty = false;
    const c = this.ctx;
    c.clearRect(0, 0, W, H);
    c.fillStyle = 'rgba(20,24,32,0.92)';
    c.fillRect(0, 0, W, H);
    c.fillStyle = '#fff';
    c.font = 'bold 40px sans-serif';
    c.fillText('HyperGuider XR', 20, 52);
    c.font = '30px sans-serif';
    this.lines.forEach((t, i) => c.fillText(t, 20, 100 + i * 40));
    if (this.legend) {
      const { title, lo, hi } = this.legend;
      const y = 260;
      c.fillText(title, 20, y);
      const g = c.createLinearGradient(20, 0, 620, 0);
      this.colormap.forEach((s, i) => g.addColorStop(i / (this.colormap.length - 1), `rgb(${s[0]},${s[1]},${s[2]})`));
      c.fillStyle = g;
      c.fillRect(20, y + 12, 600, 24);
      c.fillStyle = '#fff';
      c.font = '24px sans-serif';
      c.fillText(lo.toPrecision(3), 20, y + 64);
      c.fillText(hi.toPrecision(3), 560, y + 64);
    }
    c.font = '22px sans-serif';
    this.terrains.forEach((t, i) => {
      c.fillStyle = `rgb(${t.color[0]},${t.color[1]},${t.color[2]})`;
      c.fillRect(660, 236 + i * 30, 20, 20);
      c.fillStyle = '#fff';
      c.fillText(`${t.name} (${t.cost})`, 690, 254 + i * 30);
    });
    for (const b of this.buttons) {
      const [x, y, w, h] = this.rect(b);
      const on = b.active ? b.active() : false;
      c.fillStyle = on ? '#2f7de1' : '#3a4150';
      c.fillRect(x, y, w, h);
      c.fillStyle = '#fff';
      c.font = '28px sans-serif';
      const tw = c.measureText(b.label).width;
      c.fillText(b.label, x + (w - tw) / 2, y + 42);
    }
    this.texture.needsUpdate = true;
  }
}
