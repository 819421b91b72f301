// Occupied voxels as one InstancedMesh of unit cubes, coloured by height.
import * as THREE from "three";

const Z_LOW = -0.5, Z_HIGH = 6.0; // colour ramp range, m

function heightColor(z, out) {
  const t = Math.min(Math.max((z - Z_LOW) / (Z_HIGH - Z_LOW), 0), 1);
  return out.setHSL(0.66 * (1 - t), 0.85, 0.5); // blue (low) -> red (high)
}

export class VoxelLayer {
  constructor(scene) {
    this.scene = scene;
    this.geometry = new THREE.BoxGeometry(1, 1, 1);
    this.material = new THREE.MeshLambertMaterial({ color: 0xffffff });
    this.size = 0;
    this.count = 0;
    this.keys = []; // instance index -> key
    this.index = new Map(); // key -> instance index
    this.mesh = null;
    this.allocate(4096);
    this.m = new THREE.Matrix4();
    this.c = new THREE.Color();
  }
  allocate(capacity) {
    const mesh = new THREE.InstancedMesh(this.geometry, this.material, capacity);
    mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    mesh.setColorAt(0, new THREE.Color()); // creates instanceColor
    mesh.frustumCulled = false;
    if (this.mesh) {
      mesh.instanceMatrix.array.set(this.mesh.instanceMatrix.array.subarray(0, 16 * this.count));
      mesh.instanceColor.array.set(this.mesh.instanceColor.array.subarray(0, 3 * this.count));
      this.scene.remove(this.mesh);
      this.mesh.dispose();
    }
    mesh.count = this.count;
    this.mesh = mesh;
    this.scene.add(mesh);
  }
  setSize(size) {
    if (size !== this.size && this.count > 0) this.clear();
    this.size = size;
  }
  clear() {
    this.count = 0;
    this.keys = [];
    this.index.clear();
    this.mesh.count = 0;
    this.changed = true;
  }
  // Float32Array of x,y,z triples (map frame, m).
  add(coords) {
    const n = coords.length / 3;
    if (this.count + n > this.mesh.instanceMatrix.count) {
      let cap = this.mesh.instanceMatrix.count;
      while (cap < this.count + n) cap *= 2;
      this.allocate(cap);
    }
    const s = this.size;
    for (let i = 0; i < n; ++i) {
      const x = coords[3 * i], y = coords[3 * i + 1], z = coords[3 * i + 2];
      const key = `${x},${y},${z}`;
      if (this.index.has(key)) continue;
      const k = this.count++;
      this.m.makeScale(s, s, s).setPosition(x, y, z);
      this.mesh.setMatrixAt(k, this.m);
      this.mesh.setColorAt(k, heightColor(z, this.c));
      this.index.set(key, k);
      this.keys[k] = key;
    }
    this.mesh.count = this.count;
    this.changed = true;
  }
  // Uploads the instance buffers once per rendered frame, however many frames arrived.
  flush() {
    if (!this.changed) return;
    this.changed = false;
    this.mesh.instanceMatrix.needsUpdate = true;
    this.mesh.instanceColor.needsUpdate = true;
  }
  remove(coords) {
    const mat = this.mesh.instanceMatrix.array, col = this.mesh.instanceColor.array;
    for (let i = 0; i < coords.length; i += 3) {
      const key = `${coords[i]},${coords[i + 1]},${coords[i + 2]}`;
      const k = this.index.get(key);
      if (k === undefined) continue;
      const last = --this.count;
      if (k !== last) { // move the last instance into the hole
        mat.copyWithin(16 * k, 16 * last, 16 * last + 16);
        col.copyWithin(3 * k, 3 * last, 3 * last + 3);
        this.keys[k] = this.keys[last];
        this.index.set(this.keys[k], k);
      }
      this.index.delete(key);
      this.keys.length = last;
    }
    this.mesh.count = this.count;
    this.changed = true;
  }
}
