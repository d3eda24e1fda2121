// The drawn layers, in scene coordinates (metres, z up) under the `world` group.
// Each layer is one Object3D whose visibility the panel toggles; big ones are single draw
// calls (instanced voxels and weights, merged robot bodies).
import * as THREE from 'three';

export const MAX_VOXEL_BOXES = 10000; // 12 triangles each (per eye): beyond this, square sprites
const LEG_COLORS = [0xdc3232, 0x32a03c, 0xe6b414, 0x963cc8];

export const LAYERS = [
  ['scene', 'Scene', true],
  ['voxels', 'Voxels', false],
  ['standable', 'Standable', false],
  ['weights', 'Weights', true],
  ['actions', 'Actions', true],
  ['global', 'Global', true],
  ['local', 'Local', true],
  ['footholds', 'Feet', true],
  ['robot', 'Robot', true],
  ['edits', 'Edits', true],
];

function rgb(c) {
  return new THREE.Color(c[0] / 255, c[1] / 255, c[2] / 255);
}

function meshGeometry(v, f) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(v.data, 3));
  g.setIndex(new THREE.BufferAttribute(f.data, 1));
  g.computeVertexNormals();
  return g;
}

function colorsAttr(u8) {
  const out = new Float32Array(u8.length);
  for (let i = 0; i < u8.length; i++) out[i] = u8[i] / 255;
  return out;
}

function points(pos, colors, size, color) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  if (colors) g.setAttribute('color', new THREE.BufferAttribute(colorsAttr(colors), 3));
  const m = new THREE.PointsMaterial({ size, sizeAttenuation: true, vertexColors: !!colors });
  if (color !== undefined) m.color.set(color);
  return new THREE.Points(g, m);
}

function instancedBoxes(centers, colors, sx, sy, sz, opacity = 1) {
  const n = centers.length / 3;
  const mat = new THREE.MeshLambertMaterial({ transparent: opacity < 1, opacity });
  const mesh = new THREE.InstancedMesh(new THREE.BoxGeometry(sx, sy, sz), mat, Math.max(n, 1));
  mesh.count = n;
  const m = new THREE.Matrix4();
  const c = new THREE.Color();
  for (let i = 0; i < n; i++) {
    m.makeTranslation(centers[3 * i], centers[3 * i + 1], centers[3 * i + 2]);
    mesh.setMatrixAt(i, m);
    c.setRGB(colors[3 * i] / 255, colors[3 * i + 1] / 255, colors[3 * i + 2] / 255);
    mesh.setColorAt(i, c);
  }
  mesh.instanceMatrix.needsUpdate = true;
  if (mesh.instanceColor) mesh.instanceColor.needsUpdate = true;
  mesh.frustumCulled = false;
  return mesh;
}

function line(pts, color, opacity = 1) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(pts, 3));
  return new THREE.Line(g, new THREE.LineBasicMaterial({ color, transparent: opacity < 1, opacity }));
}

function clear(group) {
  for (const child of [...group.children]) {
    group.remove(child);
    child.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
      if (o.material) o.material.dispose();
    });
  }
}

function poseMarker(color, length) {
  const g = new THREE.Group();
  const cone = new THREE.Mesh(
    new THREE.ConeGeometry(length * 0.25, length, 12),
    new THREE.MeshLambertMaterial({ color }),
  );
  cone.rotation.z = -Math.PI / 2; // cone points along +x (the pose's heading)
  cone.position.x = length * 0.3;
  const ball = new THREE.Mesh(
    new THREE.SphereGeometry(length * 0.22, 12, 8),
    new THREE.MeshLambertMaterial({ color }),
  );
  g.add(cone, ball);
  return g;
}

/** All layers of one scene; `apply*` take protocol messages. */
export class Layers {
  constructor(world) {
    this.world = world;
    this.groups = {};
    for (const [key, , on] of LAYERS) {
      const g = new THREE.Group();
      g.name = key;
      g.visible = on;
      world.add(g);
      this.groups[key] = g;
    }
    this.preview = new THREE.Group();
    this.groups.global.add(this.preview);
    this.obstacleMeshes = new Map(); // id -> mesh (pickable)
    this.waypointMeshes = new Map();
    this.surfaces = []; // pickable scene meshes
    this.bodies = [];
    this.poses = null;
    this.frame = 0;
    this.voxelSize = 0.05;
    this.standingHeight = 0.3;
  }

  setVisible(key, on) {
    this.groups[key].visible = on;
  }

  applyScene(msg) {
    for (const key of Object.keys(this.groups)) clear(this.groups[key]);
    this.preview = new THREE.Group();
    this.groups.global.add(this.preview);
    this.obstacleMeshes.clear();
    this.waypointMeshes.clear();
    this.surfaces = [];
    this.bodies = [];
    this.poses = null;
    const A = msg.arrays;
    this.voxelSize = msg.voxel_size;
    this.standingHeight = msg.standing_height;
    msg.meshes.forEach((m, i) => {
      const mesh = new THREE.Mesh(
        meshGeometry(A[`mesh${i}_vertices`], A[`mesh${i}_faces`]),
        new THREE.MeshLambertMaterial({ color: rgb(m.color), side: THREE.DoubleSide, flatShading: true }),
      );
      mesh.name = m.name;
      this.groups.scene.add(mesh);
      this.surfaces.push(mesh);
    });
    const vs = msg.voxel_size;
    const vox = A.voxels.data;
    if (vox.length / 3 <= MAX_VOXEL_BOXES) {
      this.groups.voxels.add(instancedBoxes(vox, A.voxel_colors.data, vs * 0.92, vs * 0.92, vs * 0.92));
    } else {
      this.groups.voxels.add(points(vox, A.voxel_colors.data, vs));
    }
    msg.bodies.forEach((b, k) => {
      const mesh = new THREE.Mesh(
        meshGeometry(A[`body${k}_vertices`], A[`body${k}_faces`]),
        new THREE.MeshLambertMaterial({ color: rgb(b.color) }),
      );
      mesh.name = b.name;
      mesh.visible = false; // until a pose arrives
      this.groups.robot.add(mesh);
      this.bodies.push(mesh);
    });
  }

  // The standable cells with the boxes, from the planner's copy for one edit state (a frame of
  // their own: the scene frame is built once per session, these change with every box).
  applyStandable(msg) {
    clear(this.groups.standable);
    this.standableVersion = msg.version;
    const vs = this.voxelSize || 0.05;
    this.groups.standable.add(points(msg.arrays.points.data, null, vs * 0.35, 0x28b4aa));
  }

  applyState(msg) {
    const g = this.groups.edits;
    clear(g);
    this.obstacleMeshes.clear();
    this.waypointMeshes.clear();
    const size = Math.max(this.standingHeight * 1.2, 0.15);
    const start = poseMarker(0x2eaa4a, size);
    start.name = 'start';
    const goal = poseMarker(0xd23c3c, size);
    goal.name = 'goal';
    for (const [obj, p] of [[start, msg.start], [goal, msg.goal]]) {
      obj.position.fromArray(p.position);
      obj.rotation.z = p.yaw;
      g.add(obj);
    }
    for (const o of msg.obstacles) {
      const mesh = new THREE.Mesh(
        new THREE.BoxGeometry(1, 1, 1),
        new THREE.MeshLambertMaterial({ color: 0xeb8c28, transparent: true, opacity: 0.75 }),
      );
      mesh.add(new THREE.LineSegments(
        new THREE.EdgesGeometry(new THREE.BoxGeometry(1, 1, 1)),
        new THREE.LineBasicMaterial({ color: 0x663300 }),
      ));
      mesh.position.fromArray(o.center);
      mesh.scale.fromArray(o.size);
      mesh.rotation.z = o.yaw;
      mesh.userData = { kind: 'obstacle', id: o.id, size: [...o.size], yaw: o.yaw };
      g.add(mesh);
      this.obstacleMeshes.set(o.id, mesh);
    }
    for (const w of msg.waypoints) {
      const mesh = new THREE.Mesh(
        new THREE.SphereGeometry(Math.max(this.voxelSize * 1.5, 0.06), 16, 10),
        new THREE.MeshLambertMaterial({ color: 0x8c46d2 }),
      );
      mesh.position.fromArray(w.position);
      mesh.userData = { kind: 'waypoint', id: w.id };
      g.add(mesh);
      this.waypointMeshes.set(w.id, mesh);
    }
  }

  applyPreview(msg) {
    clear(this.preview);
    const pts = msg.arrays.points.data;
    if (pts.length >= 6) this.preview.add(line(pts, 0x96b4eb, 0.8));
  }

  applyResult(msg) {
    const A = msg.arrays;
    for (const key of ['local', 'footholds']) clear(this.groups[key]);
    for (const child of [...this.groups.global.children]) {
      if (child !== this.preview) this.groups.global.remove(child);
    }
    clear(this.preview);
    if (A.global.data.length >= 6) this.groups.global.add(line(A.global.data, 0x286ee6));
    if (A.trunk.data.length >= 6) this.groups.local.add(line(A.trunk.data, 0xf0781e));
    const legs = A.foothold_legs.data;
    const fc = new Uint8Array(legs.length * 3);
    legs.forEach((leg, i) => {
      const c = new THREE.Color(LEG_COLORS[leg % 4]);
      fc[3 * i] = c.r * 255;
      fc[3 * i + 1] = c.g * 255;
      fc[3 * i + 2] = c.b * 255;
    });
    if (legs.length) this.groups.footholds.add(points(A.footholds.data, fc, this.voxelSize * 0.5));
    this.poses = A.poses.shape[0] ? A.poses : null;
    this.showFrame(this.poses ? this.poses.shape[0] - 1 : 0);
  }

  applyWeights(msg) {
    const A = msg.arrays;
    clear(this.groups.weights);
    clear(this.groups.actions);
    const vs = this.voxelSize;
    if (A.centers.data.length) {
      this.groups.weights.add(
        instancedBoxes(A.centers.data, A.colors.data, vs * 0.9, vs * 0.9, vs * 0.25, 0.85),
      );
    }
    const seg = A.action_segments.data;
    if (seg.length) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(seg, 3));
      const ac = A.action_colors.data;
      const cols = new Float32Array((seg.length / 3) * 3);
      for (let i = 0; i < ac.length / 3; i++) {
        for (let e = 0; e < 2; e++) {
          for (let k = 0; k < 3; k++) cols[6 * i + 3 * e + k] = ac[3 * i + k] / 255;
        }
      }
      g.setAttribute('color', new THREE.BufferAttribute(cols, 3));
      this.groups.actions.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true })));
    }
  }

  /** Pose every robot body at local-path state k (clamped). */
  showFrame(k) {
    if (!this.poses) return;
    const n = this.poses.shape[0];
    const b = this.poses.shape[1];
    k = Math.max(0, Math.min(n - 1, Math.round(k)));
    this.frame = k;
    const d = this.poses.data;
    for (let j = 0; j < Math.min(b, this.bodies.length); j++) {
      const o = (k * b + j) * 7;
      const mesh = this.bodies[j];
      mesh.position.set(d[o], d[o + 1], d[o + 2]);
      mesh.quaternion.set(d[o + 3], d[o + 4], d[o + 5], d[o + 6]);
      mesh.visible = true;
    }
  }

  get frames() {
    return this.poses ? this.poses.shape[0] : 0;
  }
}
