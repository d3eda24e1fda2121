// Controllers (and hand-tracking pinches, which arrive as the same WebXR select events):
// grab / move / turn / resize / delete boxes, create boxes on surfaces, point-and-click goal
// and start with the controller's heading, add and drag waypoints, press panel buttons,
// teleport (walk-in view) and move / scale the table-top with the grips.
import * as THREE from 'three';

const BUTTON_DELETE = 4; // xr-standard: A on the right controller, X on the left
const AXIS_Y = 3; // xr-standard thumbstick y

const PREVIEW_S = 0.1; // a held box or waypoint previews its global path at most this often
const PREVIEW_MOVE = 0.005; // m: and only once it has moved this far since the last preview

const tmpM = new THREE.Matrix4();
const tmpV = new THREE.Vector3();

export class Interaction {
  constructor(app) {
    this.app = app;
    this.raycaster = new THREE.Raycaster();
    this.hands = [0, 1].map((i) => this.makeHand(i));
    this.lastEdit = null; // what the last controller action sent (tests read it)
  }

  makeHand(i) {
    const { renderer, scene } = this.app;
    const controller = renderer.xr.getController(i);
    const grip = renderer.xr.getControllerGrip(i);
    const ray = new THREE.Line(
      new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3(0, 0, -1)]),
      new THREE.LineBasicMaterial({ color: 0xffffff }),
    );
    ray.scale.z = 5;
    controller.add(ray);
    grip.add(new THREE.Mesh(
      new THREE.BoxGeometry(0.04, 0.04, 0.12),
      new THREE.MeshLambertMaterial({ color: 0x555a66 }),
    ));
    scene.add(controller, grip);
    const hand = { index: i, controller, grip, ray, source: null, grab: null, stretch: null,
      squeeze: false, buttons: [] };
    controller.addEventListener('connected', (e) => { hand.source = e.data; });
    controller.addEventListener('disconnected', () => { hand.source = null; hand.grab = null; });
    controller.addEventListener('selectstart', () => this.selectStart(hand));
    controller.addEventListener('selectend', () => this.selectEnd(hand));
    controller.addEventListener('squeezestart', () => this.squeezeStart(hand));
    controller.addEventListener('squeezeend', () => { hand.squeeze = false; this.twoGrip = null; this.oneGrip = null; });
    return hand;
  }

  other(hand) {
    return this.hands[1 - hand.index];
  }

  /** The controller's pose in scene coordinates (inverse of the world group's transform). */
  inScene(obj) {
    return tmpM.copy(this.app.world.matrixWorld).invert().multiply(obj.matrixWorld).clone();
  }

  /** What the hand's ray (or the controller itself, for boxes) touches first. */
  pick(hand) {
    const { layers, panel } = this.app;
    const c = hand.controller;
    c.updateMatrixWorld(true);
    const origin = new THREE.Vector3().setFromMatrixPosition(c.matrixWorld);
    for (const mesh of layers.obstacleMeshes.values()) {
      const local = mesh.worldToLocal(origin.clone());
      if (Math.abs(local.x) <= 0.5 && Math.abs(local.y) <= 0.5 && Math.abs(local.z) <= 0.5) {
        return { kind: 'obstacle', object: mesh, point: origin.clone() };
      }
    }
    const dir = new THREE.Vector3(0, 0, -1).transformDirection(c.matrixWorld);
    this.raycaster.set(origin, dir);
    const targets = [panel.mesh];
    if (layers.groups.edits.visible) {
      targets.push(...layers.obstacleMeshes.values(), ...layers.waypointMeshes.values());
    }
    if (layers.groups.scene.visible) targets.push(...layers.surfaces);
    const hits = this.raycaster.intersectObjects(targets, false);
    if (!hits.length) return null;
    const h = hits[0];
    if (h.object === panel.mesh) return { kind: 'panel', uv: h.uv };
    const ud = h.object.userData || {};
    if (ud.kind) return { kind: ud.kind, object: h.object, point: h.point };
    return { kind: 'surface', point: h.point, dir };
  }

  /** Heading (rad, about scene z) of the hand's pointing direction. */
  heading(hand) {
    const d = new THREE.Vector3(0, 0, -1).transformDirection(this.inScene(hand.controller));
    return Math.atan2(d.y, d.x);
  }

  selectStart(hand) {
    const hit = this.pick(hand);
    if (!hit) return;
    const app = this.app;
    if (hit.kind === 'panel') {
      app.panel.clickUV(hit.uv);
      return;
    }
    if (hit.kind === 'obstacle' || hit.kind === 'waypoint') {
      const o = this.other(hand);
      if (hit.kind === 'obstacle' && o.grab && o.grab.mesh === hit.object) {
        const d0 = this.handDistance();
        hand.stretch = { d0, size0: hit.object.scale.clone() };
        return;
      }
      const pose = new THREE.Matrix4().compose(
        hit.object.position, hit.object.quaternion, new THREE.Vector3(1, 1, 1));
      hand.grab = {
        kind: hit.kind,
        mesh: hit.object,
        id: hit.object.userData.id,
        offset: this.inScene(hand.controller).invert().multiply(pose),
        size0: hit.object.scale.clone(),
        start: hit.object.position.clone(),
        previewed: hit.object.position.clone(), // where the last preview was sent from
        sincePreview: 0,
      };
      return;
    }
    const p = app.world.worldToLocal(hit.point.clone());
    const h = app.layers.standingHeight;
    const yaw = this.heading(hand);
    const tool = app.tool;
    if (tool === 'teleport') {
      app.teleport(p);
      this.lastEdit = { type: 'teleport', point: p.toArray() };
      return;
    }
    if (tool === 'box') {
      const s = 0.3;
      this.send('add_obstacle', { center: [p.x, p.y, p.z + s / 2 + 0.002], size: [s, s, s], yaw });
    } else if (tool === 'goal' || tool === 'start') {
      this.send(`set_${tool}`, { position: [p.x, p.y, p.z + h], yaw });
    } else if (tool === 'waypoint') {
      this.send('add_waypoint', { position: [p.x, p.y, p.z + h] });
    }
  }

  selectEnd(hand) {
    const o = this.other(hand);
    if (hand.stretch) {
      hand.stretch = null;
      return; // the grabbing hand sends the new size on its release
    }
    const g = hand.grab;
    hand.grab = null;
    if (!g) return;
    if (o.stretch) o.stretch = null;
    const m = g.mesh;
    if (g.kind === 'waypoint') {
      this.send('move_waypoint', { waypoint: g.id, position: m.position.toArray() });
      return;
    }
    if (m.scale.distanceTo(g.size0) > 1e-4) {
      this.send('resize_obstacle', { obstacle: g.id, size: m.scale.toArray() });
    }
    if (m.position.distanceTo(g.start) > 1e-4 || Math.abs(m.rotation.z - m.userData.yaw) > 1e-4) {
      this.send('move_obstacle', { obstacle: g.id, center: m.position.toArray(), yaw: m.rotation.z });
    }
  }

  squeezeStart(hand) {
    hand.squeeze = true;
    const app = this.app;
    if (app.view.mode !== 'table') return;
    const [a, b] = this.hands;
    if (a.squeeze && b.squeeze) {
      this.oneGrip = null;
      this.twoGrip = { ...this.gripGeometry(), view: { ...app.view, position: app.view.position.clone() } };
    } else {
      this.oneGrip = { hand, p0: this.handPos(hand), pos0: app.view.position.clone() };
    }
  }

  handPos(hand) {
    hand.controller.updateMatrixWorld(true);
    return new THREE.Vector3().setFromMatrixPosition(hand.controller.matrixWorld);
  }

  handDistance() {
    return this.handPos(this.hands[0]).distanceTo(this.handPos(this.hands[1]));
  }

  gripGeometry() {
    const l = this.handPos(this.hands[0]);
    const r = this.handPos(this.hands[1]);
    return { mid: l.clone().add(r).multiplyScalar(0.5), d: l.distanceTo(r),
      angle: Math.atan2(r.z - l.z, r.x - l.x) };
  }

  /** While a box or waypoint is held, the global path is previewed where it is now (the
   * session plans only the global path: no edit, no learning); letting go commits it. */
  preview(g, dt) {
    g.sincePreview += dt;
    const m = g.mesh;
    if (g.sincePreview < PREVIEW_S || m.position.distanceTo(g.previewed) < PREVIEW_MOVE) return;
    g.sincePreview = 0;
    g.previewed.copy(m.position);
    this.previews = (this.previews || 0) + 1; // tests read it
    if (g.kind === 'waypoint') {
      this.app.bridge.send('move_waypoint',
        { waypoint: g.id, position: m.position.toArray(), preview: true });
    } else {
      this.app.bridge.send('move_obstacle',
        { obstacle: g.id, center: m.position.toArray(), yaw: m.rotation.z, preview: true });
    }
  }

  send(type, fields) {
    this.lastEdit = { type, ...fields };
    this.app.bridge.send(type, fields);
  }

  /** Per XR frame: drags follow the hands, sticks resize, grips move the table. */
  update(dt) {
    const app = this.app;
    for (const hand of this.hands) {
      const gp = hand.source && hand.source.gamepad;
      const pressed = gp ? gp.buttons.map((b) => b.pressed) : [];
      const g = hand.grab;
      if (g) {
        const m = this.inScene(hand.controller).multiply(g.offset);
        const pos = new THREE.Vector3();
        const q = new THREE.Quaternion();
        m.decompose(pos, q, tmpV);
        g.mesh.position.copy(pos);
        if (g.kind === 'obstacle') {
          g.mesh.rotation.set(0, 0, new THREE.Euler().setFromQuaternion(q, 'ZYX').z);
          const axis = gp && gp.axes.length > AXIS_Y ? gp.axes[AXIS_Y] : 0;
          if (Math.abs(axis) > 0.1) g.mesh.scale.multiplyScalar(Math.exp(-axis * dt));
          const o = this.other(hand);
          if (o.stretch) g.mesh.scale.copy(o.stretch.size0).multiplyScalar(this.handDistance() / o.stretch.d0);
          g.mesh.scale.clampScalar(0.02, 10);
          if (pressed[BUTTON_DELETE] && !hand.buttons[BUTTON_DELETE]) {
            hand.grab = null;
            this.send('remove_obstacle', { obstacle: g.id });
          }
        }
        if (hand.grab) this.preview(g, dt);
      }
      hand.buttons = pressed;
    }
    if (this.twoGrip && app.view.mode === 'table') {
      const t = this.twoGrip;
      const now = this.gripGeometry();
      const k = now.d / Math.max(t.d, 1e-3);
      const dyaw = t.angle - now.angle;
      const rel = t.view.position.clone().sub(t.mid).applyAxisAngle(new THREE.Vector3(0, 1, 0), dyaw).multiplyScalar(k);
      app.view.scale = t.view.scale * k;
      app.view.yaw = t.view.yaw + dyaw;
      app.view.position.copy(now.mid).add(rel);
      app.applyView();
    } else if (this.oneGrip && app.view.mode === 'table') {
      const g = this.oneGrip;
      app.view.position.copy(g.pos0).add(this.handPos(g.hand).sub(g.p0));
      app.applyView();
    }
  }
}
