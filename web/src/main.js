// HyperGuider's WebXR client: the live session from the bridge, in a headset or a plain page.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { Bridge, PROTOCOL } from './net.js';
import { LAYERS, Layers } from './layers.js';
import { Panel } from './panel.js';
import { Interaction } from './interact.js';

const Z_UP = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), -Math.PI / 2);
const Y_AXIS = new THREE.Vector3(0, 1, 0);
const TOOLS = [['box', 'Box'], ['goal', 'Goal'], ['start', 'Start'], ['waypoint', 'Waypt'], ['teleport', 'Teleport']];

class App {
  constructor() {
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.renderer.setSize(window.innerWidth, window.innerHeight);
    this.renderer.xr.enabled = true;
    this.renderer.xr.setReferenceSpaceType('local-floor');
    document.body.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1d2230);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444455, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, 6, 2);
    this.scene.add(sun);
    this.camera = new THREE.PerspectiveCamera(60, window.innerWidth / window.innerHeight, 0.02, 200);
    this.camera.position.set(0, 1.6, 1.2);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, 0.8, -0.7);
    this.world = new THREE.Group();
    this.world.name = 'world';
    this.scene.add(this.world);
    this.layers = new Layers(this.world);
    this.bounds = [[-1, -1, 0], [1, 1, 1]];
    this.view = { mode: 'table', scale: 0.2, yaw: 0, position: new THREE.Vector3(0, 0.8, -0.7) };
    this.tool = 'goal';
    this.playing = false;
    this.state = null;
    this.status = null;
    this.epoch = 0;
    this.version = -1;
    this.resultVersion = -1;
    this.log = []; // [type, version, receivedAt] of every update (tests, benchmarks)
    this.errors = [];
    this.refused = null; // why this page stopped talking to the server (a protocol mismatch)
    this.frameTimes = [];
    this.connection = 'connecting';
    this.panel = new Panel(this.makeButtons());
    this.panel.onClick = () => this.refreshPanel();
    this.scene.add(this.panel.mesh);
    document.getElementById('panel-slot').appendChild(this.panel.canvas);
    const token = new URLSearchParams(location.search).get('token');
    const ws = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/xr/ws${token ? `?token=${encodeURIComponent(token)}` : ''}`;
    this.bridge = new Bridge(ws, (m) => this.onMessage(m), (s) => { this.connection = s; this.refreshPanel(); });
    this.interaction = new Interaction(this);
    this.renderer.xr.addEventListener('sessionstart', () => this.setView('table'));
    this.renderer.xr.addEventListener('sessionend', () => this.fitCamera());
    window.addEventListener('resize', () => {
      this.camera.aspect = window.innerWidth / window.innerHeight;
      this.camera.updateProjectionMatrix();
      this.renderer.setSize(window.innerWidth, window.innerHeight);
    });
    this.applyView();
    this.placePanel();
    this.last = performance.now();
    this.renderer.setAnimationLoop((t, frame) => this.frame(t, frame));
  }

  makeButtons() {
    const b = [];
    const send = (type, f = {}) => () => this.bridge.send(type, f);
    [['learn', 'Learn', send('learn', { max_iterations: 10 })], ['iterate', '1 iteration', send('iterate')],
      ['undo', 'Undo', send('undo')], ['redo', 'Redo', send('redo')]].forEach(([key, label, action], i) => {
      b.push({ key, label, row: 0, col: i + (i > 1 ? 0 : 0), action, span: 1 });
    });
    b.push({ key: 'play', label: 'Play', row: 0, col: 4, action: () => { this.playing = !this.playing; }, active: () => this.playing });
    b.push({ key: 'view', label: 'Walk-in', row: 0, col: 5, action: () => this.setView(this.view.mode === 'table' ? 'walk' : 'table'), active: () => this.view.mode === 'walk' });
    TOOLS.forEach(([key, label], i) => b.push({ key: `tool-${key}`, label, row: 1, col: i, action: () => { this.tool = key; }, active: () => this.tool === key }));
    LAYERS.forEach(([key, label], i) => b.push({
      key: `layer-${key}`, label, row: 2 + Math.floor(i / 6), col: i % 6,
      action: () => this.layers.setVisible(key, !this.layers.groups[key].visible),
      active: () => this.layers.groups[key].visible,
    }));
    return b;
  }

  // ---------------------------------------------------------------- views
  applyView() {
    const v = this.view;
    this.world.position.copy(v.position);
    this.world.quaternion.setFromAxisAngle(Y_AXIS, v.yaw).multiply(Z_UP);
    this.world.scale.setScalar(v.scale);
    this.world.updateMatrixWorld(true);
  }

  /** 'table': the scene scaled to ~1 m in front of the operator; 'walk': 1:1, standing at the start. */
  setView(mode) {
    const [lo, hi] = this.bounds;
    if (mode === 'table') {
      const extent = Math.max(hi[0] - lo[0], hi[1] - lo[1], 0.1);
      this.view.mode = 'table';
      this.view.scale = 1.0 / extent;
      this.view.yaw = 0;
      this.applyView();
      const c = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]);
      this.view.position.add(new THREE.Vector3(0, 0.8, -0.7).sub(this.world.localToWorld(c)));
    } else {
      const s = this.state ? this.state.start.position : [lo[0], 0, lo[2]];
      this.view.mode = 'walk';
      this.view.scale = 1;
      this.view.yaw = Math.PI / 2; // the scene's +x (start → goal in the built-ins) ahead
      this.applyView();
      const feet = new THREE.Vector3(s[0], s[1], s[2] - this.layers.standingHeight);
      this.view.position.add(new THREE.Vector3(0, 0, 0).sub(this.world.localToWorld(feet)));
      if (this.tool === 'box') this.tool = 'teleport';
    }
    this.applyView();
    this.placePanel();
    if (!this.renderer.xr.isPresenting) this.fitCamera();
    this.refreshPanel();
  }

  /** Walk-in: put scene point p (scene coords) under the operator's feet. */
  teleport(p) {
    const head = this.head || new THREE.Vector3();
    const target = new THREE.Vector3(head.x, 0, head.z);
    this.view.position.add(target.sub(this.world.localToWorld(p.clone())));
    this.applyView();
  }

  placePanel() {
    this.panel.mesh.position.set(-0.6, 1.3, -0.75);
    this.panel.mesh.rotation.set(-0.15, 0.5, 0);
  }

  fitCamera() {
    const box = new THREE.Box3().setFromObject(this.layers.groups.scene);
    if (box.isEmpty()) return;
    const c = box.getCenter(new THREE.Vector3());
    const r = box.getSize(new THREE.Vector3()).length() / 2;
    this.controls.target.copy(c);
    this.camera.position.copy(c).add(new THREE.Vector3(0, r * 0.9, r * 1.4));
    this.controls.update();
  }

  // ---------------------------------------------------------------- messages
  onMessage(m) {
    if (this.refused) return;
    this.log.push([m.type, m.version, m.receivedAt]);
    if (this.log.length > 5000) this.log.splice(0, 1000);
    switch (m.type) {
      case 'hello':
        if (m.protocol !== PROTOCOL) {
          this.refuse(`the server speaks XR protocol ${m.protocol}, this page ${PROTOCOL}: reload the page (or update the server)`);
          return;
        }
        this.epoch = m.epoch;
        break;
      case 'scene':
        this.version = -1;
        this.resultVersion = -1;
        this.bounds = m.bounds;
        this.meta = { name: m.name, robot: m.robot, voxel_size: m.voxel_size };
        this.layers.applyScene(m);
        this.panel.terrains = m.terrains;
        this.panel.colormap = m.colormap;
        this.setView(this.view.mode);
        break;
      case 'standable':
        this.layers.applyStandable(m);
        break;
      case 'state':
        if (m.version < this.version) return; // an older snapshot than the one on show
        this.version = m.version;
        this.state = m;
        this.layers.applyState(m);
        break;
      case 'global_path':
        if (m.version === this.version) {
          this.layers.applyPreview(m);
          this.globalPath = { version: m.version, points: Array.from(m.arrays.points.data) };
        }
        break;
      case 'result':
        if (m.version !== this.version) return; // stale: computed for another edit state
        this.resultVersion = m.version;
        this.layers.applyResult(m);
        this.globalPath = { version: m.version, points: Array.from(m.arrays.global.data) };
        break;
      case 'weights':
        this.layers.applyWeights(m);
        this.panel.legend = { title: `positional weight (${m.arrays.values.shape[0]} cells)`, lo: m.range[0], hi: m.range[1] };
        break;
      case 'status':
        if (m.version < this.version) return;
        this.status = m;
        break;
      case 'error':
        this.errors.push(m.message);
        this.notice = m.message;
        break;
      case 'notice':
        this.notice = m.message;
        break;
      default:
        break;
    }
    this.refreshPanel();
  }

  /** Stop for good with `why` shown on the page and on the panel. */
  refuse(why) {
    this.refused = why;
    this.notice = why;
    this.errors.push(why);
    this.bridge.stop();
    this.connection = 'refused';
    let el = document.getElementById('protocol-error');
    if (!el) {
      el = document.createElement('div');
      el.id = 'protocol-error';
      el.setAttribute('role', 'alert');
      document.getElementById('overlay').prepend(el);
    }
    el.textContent = why;
    this.refreshPanel();
  }

  refreshPanel() {
    const s = this.status;
    const lines = [`${this.meta ? `${this.meta.name} · ${this.meta.robot}` : ''}  [${this.connection}]  v${this.version}`];
    if (s) {
      lines.push(`${s.status}${s.detail ? ` – ${s.detail}` : ''}${s.progress ? `  (${s.progress.states} states)` : ''}`);
      const r = s.row;
      lines.push(r ? `iter ${r.index}: ${r.time_s.toFixed(2)} s · ${r.states} states · ${r.requests} requests · ${r.length_m.toFixed(2)} m` : 'no iteration yet');
    }
    lines.push(`tool: ${this.tool}   view: ${this.view.mode}`);
    if (this.notice) lines.push(`⚠ ${this.notice.slice(0, 60)}`);
    this.panel.lines = lines;
    this.panel.dirty = true;
  }

  // ---------------------------------------------------------------- frame
  frame(t, xrFrame) {
    const now = performance.now();
    if (xrFrame) {
      const pose = xrFrame.getViewerPose(this.renderer.xr.getReferenceSpace());
      if (pose) this.head = new THREE.Vector3().copy(pose.transform.position);
    }
    const dt = Math.min(0.1, (now - this.last) / 1000);
    this.frameTimes.push(now - this.last);
    if (this.frameTimes.length > 240) this.frameTimes.shift();
    this.last = now;
    if (this.renderer.xr.isPresenting) this.interaction.update(dt);
    else this.controls.update();
    if (this.playing && this.layers.frames) {
      this.playClock = (this.playClock || 0) + dt * 25;
      if (this.playClock >= 1) {
        const n = Math.floor(this.playClock);
        this.playClock -= n;
        this.layers.showFrame((this.layers.frame + n) % this.layers.frames);
      }
    }
    this.panel.mesh.visible = this.renderer.xr.isPresenting; // the page has the DOM copy
    this.panel.draw();
    this.renderer.render(this.scene, this.camera);
    this.info = { ...this.renderer.info.render };
  }
}

async function setupVRButton(app) {
  const button = document.getElementById('enter-vr');
  const why = document.getElementById('vr-why');
  let reason = '';
  if (!('xr' in navigator)) {
    reason = window.isSecureContext
      ? 'This browser has no WebXR. Open this page in a headset browser (Quest Browser, Wolvic).'
      : 'WebXR needs a secure context: open this page over https (hyperguider serve --tls-cert/--tls-key) or through localhost (adb reverse), see docs/xr.md.';
  } else if (!(await navigator.xr.isSessionSupported('immersive-vr').catch(() => false))) {
    reason = 'No VR headset found (immersive-vr unsupported here). This page stays a 3D viewer: drag to orbit, scroll to zoom.';
  }
  if (reason) {
    button.textContent = 'VR unavailable';
    why.textContent = reason;
    button.onclick = () => { why.hidden = !why.hidden; };
    return;
  }
  button.textContent = 'Enter VR';
  why.textContent = '';
  button.onclick = () => app.enterVR();
}

App.prototype.enterVR = async function enterVR() {
  const session = await navigator.xr.requestSession('immersive-vr', {
    optionalFeatures: ['local-floor', 'bounded-floor', 'hand-tracking'],
  });
  await this.renderer.xr.setSession(session);
  return true;
};

const app = new App();
setupVRButton(app);

// Read-only view of the client's state for tests and benchmarks.
window.__hgxr = {
  app,
  THREE,
  get version() { return app.version; },
  get resultVersion() { return app.resultVersion; },
  get state() { return app.state; },
  get status() { return app.status; },
  get globalPath() { return app.globalPath; },
  get presenting() { return app.renderer.xr.isPresenting; },
  get view() { return { mode: app.view.mode, scale: app.view.scale, yaw: app.view.yaw, position: app.view.position.toArray() }; },
  get info() { return app.info; },
  get frameTimes() { return [...app.frameTimes]; },
  get log() { return app.log; },
  get errors() { return app.errors; },
  get refused() { return app.refused; },
  get lastEdit() { return app.interaction.lastEdit; },
  get previews() { return app.interaction.previews || 0; },
  get previewPath() { return app.layers.preview.children.length; },
  get layers() { return Object.fromEntries(Object.entries(app.layers.groups).map(([k, g]) => [k, g.visible])); },
  get robotFrame() { return app.layers.frame; },
  get bodies() { return app.layers.bodies.map((b) => b.position.toArray()); },
  toXR: (p) => app.world.localToWorld(new THREE.Vector3(...p)).toArray(),
  fromXR: (p) => app.world.worldToLocal(new THREE.Vector3(...p)).toArray(),
  panelButtonXR: (key) => {
    const uv = app.panel.pixelOf(key);
    if (!uv) return null;
    const g = app.panel.mesh.geometry.parameters;
    app.panel.mesh.updateMatrixWorld(true);
    return app.panel.mesh.localToWorld(new THREE.Vector3((uv[0] - 0.5) * g.width, (uv[1] - 0.5) * g.height, 0)).toArray();
  },
  press: (key) => app.panel.buttons.find((b) => b.key === key).action(),
  send: (type, fields) => app.bridge.send(type, fields),
  setView: (m) => app.setView(m),
  enterVR: () => app.enterVR(),
};
