// A growable line strip (trajectory, paths) in the map frame.
import * as THREE from "three";

export class PolyLine {
  constructor(scene, color) {
    this.capacity = 0;
    this.count = 0;
    this.geometry = new THREE.BufferGeometry();
    this.line = new THREE.Line(this.geometry, new THREE.LineBasicMaterial({ color }));
    this.line.frustumCulled = false;
    this.reserve(1024);
    scene.add(this.line);
  }
  reserve(n) {
    if (n <= this.capacity) return;
    let cap = Math.max(this.capacity, 1024);
    while (cap < n) cap *= 2;
    const array = new Float32Array(3 * cap);
    if (this.positions) array.set(this.positions.subarray(0, 3 * this.count));
    this.positions = array;
    this.capacity = cap;
    this.attribute = new THREE.BufferAttribute(array, 3);
    this.attribute.setUsage(THREE.DynamicDrawUsage);
    this.geometry.setAttribute("position", this.attribute);
  }
  // points: array of [x, y, z]
  set(points) {
    this.count = 0;
    this.reserve(points.length);
    for (const p of points) this.positions.set(p, 3 * this.count++);
    this.commit();
  }
  push(p) {
    this.reserve(this.count + 1);
    this.positions.set(p, 3 * this.count++);
    this.commit();
  }
  commit() {
    this.geometry.setDrawRange(0, this.count);
    this.attribute.needsUpdate = true;
    this.geometry.computeBoundingSphere();
  }
}
