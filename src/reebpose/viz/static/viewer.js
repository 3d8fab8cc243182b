// reebpose viewer: draws one frame of OUT (voxels / surface, Reeb graph, cylinders, joints) with three.js.
// The page embeds its data as JSON in <script id="reebpose-data"> (see reebpose/viz/viewer.py).
(function () {
  'use strict';
  const data = JSON.parse(document.getElementById('reebpose-data').textContent);
  const frames = data.frames;
  const UP = new THREE.Vector3(...({ x: [1, 0, 0], y: [0, 1, 0], z: [0, 0, 1], '-x': [-1, 0, 0], '-y': [0, -1, 0], '-z': [0, 0, -1] }[data.up] || [0, 0, 1]));
  const Y = new THREE.Vector3(0, 1, 0);
  const THREE_DEG = Math.PI / 180;
  const $ = (id) => document.getElementById(id);
  const api = { ready: false, error: null, frame: 0, frames: frames.length };
  window.reebposeViewer = api;

  // --- colours: the person's left is warm, right is cool; arms and legs differ in hue ---------
  const PALETTE = {
    left_arm: ['#ff6a3d', '#ff9a6b', '#ffc6a6'], left_leg: ['#f2b50c', '#f6cf57', '#fae6a0'],
    right_arm: ['#2f7bff', '#6ea6ff', '#a8caff'], right_leg: ['#14b3a4', '#5ad3c6', '#a3ebe3'],
    head: '#ececf4', neck: '#b6e3be', torso: '#72cc82', pelvis: '#4aa864', other: '#c39bff',
  };
  function partColour(name) {
    const n = String(name).toLowerCase();
    const side = /(^|[_\s.-])(left|l)([_\s.-]|$)/.test(n) ? 'left' : /(^|[_\s.-])(right|r)([_\s.-]|$)/.test(n) ? 'right' : null;
    const leg = /(leg|thigh|shin|shank|calf|knee|foot|ankle|hip)/.test(n);
    const arm = /(arm|shoulder|elbow|hand|wrist)/.test(n);
    if (side && (leg || arm)) {
      const k = /(fore|lower|shin|shank|calf|knee|elbow)/.test(n) ? 1 : /(hand|foot|wrist|ankle)/.test(n) ? 2 : 0;
      return PALETTE[side + (leg ? '_leg' : '_arm')][k];
    }
    for (const key of ['head', 'neck']) if (n.includes(key)) return PALETTE[key];
    if (/(pelvis|waist|hip)/.test(n)) return PALETTE.pelvis;
    if (/(torso|chest|spine|trunk|abdomen|body|back)/.test(n)) return PALETTE.torso;
    return PALETTE.other;
  }
  const BONES = [['pelvis', 'neck'], ['neck', 'head'], ['neck', 'left_shoulder'], ['left_shoulder', 'left_elbow'],
    ['left_elbow', 'left_wrist'], ['neck', 'right_shoulder'], ['right_shoulder', 'right_elbow'], ['right_elbow', 'right_wrist'],
    ['pelvis', 'left_hip'], ['left_hip', 'left_knee'], ['left_knee', 'left_ankle'], ['pelvis', 'right_hip'],
    ['right_hip', 'right_knee'], ['right_knee', 'right_ankle']];

  // --- packed arrays ({type, b64}: little-endian bytes) become typed arrays on a frame's first show ---
  const TYPES = { u1: Uint8Array, u2: Uint16Array, u4: Uint32Array };
  function unpack(p) {
    const bin = atob(p.b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new TYPES[p.type](bytes.buffer);
  }
  function decoded(f) {
    if (f.decoded) return f;
    if (f.voxels) f.voxels.ijk = unpack(f.voxels.ijk);
    if (f.mesh) {
      const q = unpack(f.mesh.vertices), lo = f.mesh.lo, step = f.mesh.step, v = new Float32Array(q.length);
      for (let i = 0; i < q.length; i++) v[i] = lo[i % 3] + step[i % 3] * q[i];
      f.mesh.vertices = v;
      f.mesh.faces = unpack(f.mesh.faces);
    }
    f.decoded = true;
    return f;
  }

  // --- the extent of everything drawn, over all frames: frames the camera and sizes markers ---
  function bounds() {
    const box = new THREE.Box3();
    if (data.bounds) {
      box.set(new THREE.Vector3(...data.bounds[0]), new THREE.Vector3(...data.bounds[1]));
    } else {
      box.set(new THREE.Vector3(-0.5, -0.5, 0), new THREE.Vector3(0.5, 0.5, 1.8)).applyMatrix4(
        new THREE.Matrix4().makeRotationFromQuaternion(new THREE.Quaternion().setFromUnitVectors(new THREE.Vector3(0, 0, 1), UP)));
    }
    return box;
  }

  // --- three.js set-up -------------------------------------------------------------------------
  const view = $('view');
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (err) {
    api.error = 'WebGL is not available in this browser: ' + err.message;
    $('status').textContent = api.error;
    return;
  }
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color('#111318');
  const box = bounds();
  const centre = box.getCenter(new THREE.Vector3());
  const size = Math.max(box.getSize(new THREE.Vector3()).length(), 0.5);
  const camera = new THREE.PerspectiveCamera(35, 1, size / 200, size * 40);
  camera.up.copy(UP);
  const hemi = new THREE.HemisphereLight(0xe4ebff, 0x2a2630, 1.4);
  hemi.position.copy(UP);
  scene.add(hemi);
  const sun = new THREE.DirectionalLight(0xffffff, 2.2);
  scene.add(sun);

  function facing() {
    // the person faces left x up (left = their own left, from right to left shoulder)
    const J = data.joint_names, li = J.indexOf('left_shoulder'), ri = J.indexOf('right_shoulder');
    for (const f of frames) {
      if (!f.joints || li < 0 || ri < 0) continue;
      const left = new THREE.Vector3(...f.joints[li]).sub(new THREE.Vector3(...f.joints[ri]));
      const dir = left.cross(UP);
      if (dir.lengthSq() > 1e-8) return dir.normalize();
    }
    return (Math.abs(UP.z) > 0.5 ? new THREE.Vector3(0, -1, 0) : new THREE.Vector3(0, 0, 1)).projectOnPlane(UP).normalize();
  }
  const front = facing();
  const aside = new THREE.Vector3().crossVectors(UP, front).normalize();
  // far enough that the tallest extent fills ~70 % of the view height, seen from 30 degrees to the front-right
  const extent = box.getSize(new THREE.Vector3()), tall = Math.max(Math.abs(extent.dot(UP)), 0.6 * extent.length(), 0.3);
  const dist = (tall / 2) / Math.tan(THREE_DEG * camera.fov / 2) / 0.72;
  const eye = centre.clone().addScaledVector(front, dist * 0.87).addScaledVector(aside, dist * 0.5).addScaledVector(UP, dist * 0.18);
  camera.position.copy(eye);
  sun.position.copy(eye).addScaledVector(UP, size).addScaledVector(aside, -size * 0.5);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.enableDamping = false;
  controls.update();
  controls.saveState();

  // the floor: a grid under the lowest point, normal to the up axis
  const low = Math.min(box.min.dot(UP), box.max.dot(UP));  // along the up axis, either way
  const floorSize = Math.ceil(Math.max(size * 1.2, 2));
  const floor = new THREE.GridHelper(floorSize, floorSize * 4, 0x3a4254, 0x242a36);
  floor.quaternion.setFromUnitVectors(Y, UP);
  floor.position.copy(centre.clone().projectOnPlane(UP).addScaledVector(UP, low));
  scene.add(floor);

  // --- layers ----------------------------------------------------------------------------------
  const layers = {};
  $('truth-toggle').hidden = !frames.some((f) => f.truth);
  for (const name of ['voxels', 'mesh', 'graph', 'cylinders', 'joints', 'truth']) {
    layers[name] = new THREE.Group();
    scene.add(layers[name]);
    const box = $('layer-' + name);
    box.addEventListener('change', () => { layers[name].visible = box.checked; renderNow(); });
  }
  // one instanced mesh for all frames, with room for the largest
  const maxVoxels = frames.reduce((m, f) => Math.max(m, f.voxels ? f.voxels.count : 0), 1);
  const voxelMesh = new THREE.InstancedMesh(new THREE.BoxGeometry(1, 1, 1),
    new THREE.MeshStandardMaterial({ color: '#8d9ab4', roughness: 0.9, transparent: true, opacity: 0.28, depthWrite: false }),
    maxVoxels);
  voxelMesh.count = 0;
  layers.voxels.add(voxelMesh);
  const surfaceMaterial = new THREE.MeshStandardMaterial({ color: '#b8c3d9', roughness: 0.7, transparent: true, opacity: 0.45, depthWrite: false });
  const unitCylinder = new THREE.CylinderGeometry(1, 1, 1, 24, 1);
  const unitSphere = new THREE.SphereGeometry(1, 20, 14);
  const materials = {};
  const material = (colour, opacity) => (materials[colour + opacity] ||= new THREE.MeshStandardMaterial(
    { color: colour, roughness: 0.5, metalness: 0.05, transparent: opacity < 1, opacity }));
  const jointRadius = tall * 0.013;
  // the skeletons (Reeb graph, joints) are drawn over the body, so the opaque cylinders never hide them
  const overlays = {};
  const overlay = (colour) => (overlays[colour] ||= new THREE.MeshStandardMaterial(
    { color: colour, roughness: 0.4, emissive: colour, emissiveIntensity: 0.25 }));
  function onTop(obj, order = 10) {
    // transparent objects draw after opaque ones, then by renderOrder: these come last, untested by depth
    obj.renderOrder = order;
    obj.material.transparent = true;
    obj.material.depthTest = false;
    return obj;
  }

  function clear(group) {
    for (const child of [...group.children]) {
      if (child === voxelMesh) continue;
      group.remove(child);
      if (child.geometry && child.geometry !== unitCylinder && child.geometry !== unitSphere) child.geometry.dispose();
    }
  }

  const m4 = new THREE.Matrix4(), q0 = new THREE.Quaternion(), s3 = new THREE.Vector3(), p3 = new THREE.Vector3();
  function drawVoxels(v) {
    voxelMesh.count = 0;
    if (!v) return;
    const n = v.ijk.length / 3, edge = v.size * 0.92;
    s3.set(edge, edge, edge);
    for (let i = 0; i < n; i++) {
      p3.set(v.origin[0] + v.size * v.ijk[3 * i], v.origin[1] + v.size * v.ijk[3 * i + 1], v.origin[2] + v.size * v.ijk[3 * i + 2]);
      voxelMesh.setMatrixAt(i, m4.compose(p3, q0, s3));
    }
    voxelMesh.count = n;
    voxelMesh.instanceMatrix.needsUpdate = true;
    voxelMesh.computeBoundingSphere();
  }

  function drawMesh(m) {
    clear(layers.mesh);
    if (!m) return;
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(m.vertices, 3));
    g.setIndex(new THREE.BufferAttribute(m.faces, 1));
    g.computeVertexNormals();
    layers.mesh.add(new THREE.Mesh(g, surfaceMaterial));
  }

  function drawGraph(g) {
    clear(layers.graph);
    if (!g) return;
    const node = (i) => [g.nodes[3 * i], g.nodes[3 * i + 1], g.nodes[3 * i + 2]];
    const pos = [];
    for (let e = 0; e < g.edges.length; e += 2) pos.push(...node(g.edges[e]), ...node(g.edges[e + 1]));
    const lines = new THREE.BufferGeometry();
    lines.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
    layers.graph.add(onTop(new THREE.LineSegments(lines, new THREE.LineBasicMaterial({ color: '#ff4fd8' }))));
    const n = g.nodes.length / 3, cols = [];
    const lo = new THREE.Color('#5b2a86'), hi = new THREE.Color('#ff8ae6'), c = new THREE.Color();
    for (let i = 0; i < n; i++) cols.push(...c.copy(lo).lerp(hi, g.mu[i] ?? 0.5).toArray());
    const pts = new THREE.BufferGeometry();
    pts.setAttribute('position', new THREE.Float32BufferAttribute(g.nodes, 3));
    pts.setAttribute('color', new THREE.Float32BufferAttribute(cols, 3));
    layers.graph.add(onTop(new THREE.Points(pts, new THREE.PointsMaterial({ size: 7, sizeAttenuation: false, vertexColors: true }))));
    const marker = (i, colour, r) => {
      const s = onTop(new THREE.Mesh(unitSphere, overlay(colour)));
      s.position.set(...node(i));
      s.scale.setScalar(r);
      layers.graph.add(s);
    };
    if (g.root >= 0 && g.root < n) marker(g.root, '#ff2fb0', jointRadius * 1.1);
    for (const leaf of g.leaves || []) if (leaf < n) marker(leaf, '#ffc2f1', jointRadius * 0.8);
  }

  function drawCylinders(list) {
    clear(layers.cylinders);
    for (const c of list || []) {
      const a = new THREE.Vector3(...c.start), b = new THREE.Vector3(...c.end);
      const axis = b.clone().sub(a), length = axis.length();
      if (!(length > 0)) continue;
      const mesh = new THREE.Mesh(unitCylinder, material(partColour(c.name), 0.88));
      mesh.position.copy(a).add(b).multiplyScalar(0.5);
      mesh.quaternion.setFromUnitVectors(Y, axis.divideScalar(length));
      mesh.scale.set(c.radius, length, c.radius);
      mesh.name = c.name;
      layers.cylinders.add(mesh);
    }
  }

  // the estimate: joints coloured by body part; the ground truth: smaller white joints, grey bones
  const truthMaterial = new THREE.MeshStandardMaterial({ color: '#ffffff', emissive: '#ffffff', emissiveIntensity: 0.3, opacity: 0.75 });
  function drawSkeleton(group, joints, truth) {
    clear(group);
    if (!joints) return;
    const J = data.joint_names;
    joints.forEach((p, i) => {
      const s = onTop(new THREE.Mesh(unitSphere, truth ? truthMaterial : overlay(partColour(J[i] || ''))), truth ? 13 : 12);
      s.position.set(...p);
      s.scale.setScalar(jointRadius * (truth ? 0.6 : 1));
      group.add(s);
    });
    const pos = [], cols = [], c = new THREE.Color();
    for (const [a, b] of BONES) {
      const ia = J.indexOf(a), ib = J.indexOf(b);
      if (ia < 0 || ib < 0 || !joints[ia] || !joints[ib]) continue;
      pos.push(...joints[ia], ...joints[ib]);
      c.set(truth ? '#c8ccd6' : partColour(b));
      cols.push(...c.toArray(), ...c.toArray());
    }
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
    g.setAttribute('color', new THREE.Float32BufferAttribute(cols, 3));
    group.add(onTop(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true })), 11));
  }

  // --- frame, status line, timeline ------------------------------------------------------------
  const slider = $('slider'), status = $('status'), counter = $('counter'), playButton = $('play');
  slider.max = String(Math.max(0, frames.length - 1));

  function describe(f) {
    const parts = [`index ${f.index}`];
    if (f.status !== 'ok') return parts.concat([`FAILED: ${f.error || 'no reason given'}`]);
    parts.push('ok');
    if (f.suspect) parts.push('SUSPECT: the fit overlaps the voxels clearly less than the other frames do');
    if (f.coverage !== null && f.coverage !== undefined) parts.push(`coverage ${f.coverage.toFixed(3)}`);
    if (f.overlap !== null && f.overlap !== undefined) parts.push(`overlap ${f.overlap.toFixed(3)}`);
    if (f.error_mm !== null && f.error_mm !== undefined) parts.push(`joint error ${f.error_mm.toFixed(0)} mm`);
    if (f.cylinders && f.cylinders.length) parts.push(`${f.cylinders.length} cylinders`);
    if (f.voxels) parts.push(`${f.voxels.ijk.length / 3} shell voxels (${(f.voxels.size * 100).toFixed(1)} cm)`);
    if (f.mesh) parts.push(`${f.mesh.faces.length / 3} triangles`);
    if (f.graph) parts.push(`Reeb graph ${f.graph.nodes.length / 3} nodes, ${(f.graph.leaves || []).length} leaves`);
    return parts;
  }

  function setFrame(i) {
    if (!frames.length) { status.textContent = 'no frames in this output'; return; }
    i = Math.max(0, Math.min(frames.length - 1, Math.round(Number(i)) || 0));
    const f = decoded(frames[i]), ok = f.status === 'ok';
    api.frame = i;
    slider.value = String(i);
    drawVoxels(f.voxels);
    drawMesh(f.mesh);
    drawGraph(f.graph);
    drawCylinders(ok ? f.cylinders : null);
    drawSkeleton(layers.joints, ok ? f.joints : null, false);
    drawSkeleton(layers.truth, f.truth, true);
    status.className = ok ? 'ok' : 'failed';
    status.textContent = '';
    describe(f).forEach((text, k) => {
      if (k) status.append(' · ');
      if (text !== 'ok') { status.append(text); return; }
      const b = document.createElement('b');
      b.textContent = text;
      status.append(b);
    });
    $('failed').hidden = ok;
    counter.textContent = `frame ${i + 1} / ${frames.length}`;
    renderNow();
  }

  function drawStrip() {
    const strip = $('strip'), w = Math.max(1, strip.clientWidth);
    strip.width = w;
    const ctx = strip.getContext('2d');
    ctx.fillStyle = '#232836';
    ctx.fillRect(0, 0, w, strip.height);
    frames.forEach((f, i) => {
      ctx.fillStyle = f.status === 'ok' ? '#3f8f5a' : '#e05252';
      const x0 = Math.floor((i / frames.length) * w), x1 = Math.ceil(((i + 1) / frames.length) * w);
      ctx.fillRect(x0, 0, Math.max(1, x1 - x0 - (frames.length < w / 3 ? 1 : 0)), strip.height);
    });
  }

  function legend() {
    const names = new Set();
    frames.forEach((f) => (f.cylinders || []).forEach((c) => names.add(c.name)));
    if (!names.size) ['head', 'torso', 'left arm', 'left leg', 'right arm', 'right leg'].forEach((n) => names.add(n));
    const rows = [...names].map((name) => [name.replace(/_/g, ' '), partColour(name)]);
    if (frames.some((f) => f.truth)) rows.push(['ground truth', '#ffffff']);
    $('legend').innerHTML = '';
    for (const [label, colour] of rows) {
      const row = document.createElement('div'), sw = document.createElement('span');
      sw.className = 'sw';
      sw.style.background = colour;
      row.append(sw, document.createTextNode(label));
      $('legend').append(row);
    }
  }

  // --- playback, input, resizing ---------------------------------------------------------------
  let playing = false, last = 0;
  const period = 1000 / (data.fps > 0 ? data.fps : 30);
  function tick(t) {
    if (!playing) return;
    if (t - last >= period) {
      last = t;
      setFrame((api.frame + 1) % Math.max(1, frames.length));
    }
    requestAnimationFrame(tick);
  }
  function play(on) {
    playing = on && frames.length > 1;
    playButton.innerHTML = playing ? '&#10074;&#10074;' : '&#9654;';
    api.playing = playing;
    if (playing) { last = performance.now(); requestAnimationFrame(tick); }
  }
  playButton.addEventListener('click', () => play(!playing));
  slider.addEventListener('input', () => { play(false); setFrame(slider.value); });
  window.addEventListener('keydown', (e) => {
    if (e.target === slider && e.key !== ' ') return;  // the slider steps itself (and fires 'input')
    if (e.key === ' ') { e.preventDefault(); play(!playing); }
    else if (e.key === 'ArrowRight') { play(false); setFrame(api.frame + 1); }
    else if (e.key === 'ArrowLeft') { play(false); setFrame(api.frame - 1); }
    else if (e.key === 'r' || e.key === 'R') { controls.reset(); renderNow(); }
  });

  function renderNow() { renderer.render(scene, camera); api.renders = (api.renders || 0) + 1; }
  controls.addEventListener('change', renderNow);
  function resize() {
    const w = Math.max(1, view.clientWidth), h = Math.max(1, view.clientHeight);
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    drawStrip();
    renderNow();
  }
  window.addEventListener('resize', resize);

  legend();
  resize();
  setFrame(0);
  api.setFrame = setFrame;
  api.play = play;
  api.renderNow = renderNow;
  api.partColour = partColour;
  api.ready = true;
})();
