// The page: dexplanStart(D) builds everything from the data document D, once the
// loader below has inflated its packed arrays.
function dexplanStart(D) {
  "use strict";
  const T1 = D.grid.theta1_deg, T2 = D.grid.theta2_deg;
  const N1 = T1.length, N2 = T2.length;
  const G = D.geometry, NC = G.contacts.length, NJ = G.fingers.length;
  const mapDiv = document.getElementById("map");
  const handDiv = document.getElementById("hand");
  const CONFIG = { responsive: true, displaylogo: false, showLink: false, showSendToCloud: false };
  const DEG = Math.PI / 180;

  // ---- data -------------------------------------------------------------------------
  function bytes(s) {  // an inflated array (Uint8Array, see the loader), or plain base64
    if (s instanceof Uint8Array) return s;
    const bin = atob(s), out = new Uint8Array(bin.length);
    for (let k = 0; k < bin.length; k++) out[k] = bin.charCodeAt(k);
    return out;
  }
  function floats(s) {  // little-endian float32 (every browser platform is little-endian)
    const b = bytes(s);
    return new Float32Array(b.buffer, b.byteOffset, b.byteLength / 4);
  }
  function uint32s(s) {
    const b = bytes(s);
    return new Uint32Array(b.buffer, b.byteOffset, b.byteLength / 4);
  }
  const CTRL = D.controls;
  const SHEETS = {};
  for (const name of Object.keys(D.sheets)) {
    const src = D.sheets[name];
    const label = bytes(src.label), hasPose = bytes(src.has_pose);
    const slot = new Int32Array(label.length).fill(-1);
    let m = 0;
    for (let c = 0; c < label.length; c++) if (hasPose[c]) slot[c] = m++;
    const v = {};
    for (const key of Object.keys(src.values)) {
      v[key] = src.values[key] === null ? null : floats(src.values[key]);
    }
    // the direction- and mu-dependent data of the valid cells and their neighbours
    let dir = null;
    const X = src.directional;
    if (X && CTRL.available) {
      const cells = uint32s(X.cells), dslot = new Int32Array(label.length).fill(-1);
      for (let k = 0; k < cells.length; k++) dslot[cells[k]] = k;
      dir = { n: X.n, cells: cells, slot: dslot, k: floats(X.k), mm: floats(X.mu_max),
        wn: floats(X.wn), wt: floats(X.wt), tau0: floats(X.tau0), tauN: floats(X.tau_n),
        tauT: floats(X.tau_t), cache: null };
    }
    const curves = (src.curves || []).map(function (cv) {
      return { kind: cv.kind, contact: cv.contact, xy: floats(cv.xy) };
    });
    SHEETS[name] = { label: label, hasPose: hasPose, slot: slot, v: v, ranges: src.ranges,
      zoom: src.zoom, dir: dir, curves: curves, z: {}, text: {} };
  }
  const MAPS = {};
  for (const m of D.maps) MAPS[m.key] = m;

  // ---- the mu and direction controls' state, and the values they give --------------------
  const MAPS_W = CTRL.joint_velocity.slice();
  const state = { mu: CTRL.mu, w: MAPS_W.slice(), scale: "linear", zoom: "valid",
    rolling: true, limits: true, stability: true };
  function atMaps() {  // the maps' own mu and direction: the maps' values are shown
    return state.mu === CTRL.mu && state.w[0] === MAPS_W[0] && state.w[1] === MAPS_W[1];
  }
  function stateKey() { return state.mu + "|" + state.w[0] + "|" + state.w[1]; }
  function det3(a, b, c) {  // columns a, b, c
    return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
      a[2] * (b[0] * c[1] - b[1] * c[0]);
  }
  // mu_max, the margin, xi, c_n, c_t and tau of every direction cell of a sheet at the
  // state's mu and direction (docs/mechanics.md sections 7-10): xi = K w; the sign
  // pattern of xi picks mu_max from the table; the all-sliding forces solve
  // (W_n - mu W_t Xi R) c_n = -g_ext by Cramer's rule, c_t = -mu r_i sign(xi_i) c_n,i;
  // tau = tau0 + tau_n c_n + tau_t c_t
  function dirValues(sheet) {
    const X = SHEETS[sheet].dir;
    if (X === null) return null;
    const key = stateKey();
    if (X.cache !== null && X.cache.key === key) return X.cache;
    const n = X.n, w = state.w, mu = state.mu, r = CTRL.ratio, tol = CTRL.rolling_tol;
    const mg = CTRL.g_ext.map(function (x) { return -x; }), NP = 1 << NC;
    const out = { key: key, mu_max: new Float64Array(n), margin: new Float64Array(n),
      xi: new Float64Array(n * NC), cn: new Float64Array(n * NC),
      ct: new Float64Array(n * NC), tau: new Float64Array(n * NJ) };
    const sgn = new Array(NC), cols = new Array(NC);
    for (let c = 0; c < n; c++) {
      let pattern = 0, rolls = false, margin = Infinity;
      for (let i = 0; i < NC; i++) {
        let xi = 0, kk = 0;
        for (let j = 0; j < NJ; j++) {
          const v = X.k[(c * NC + i) * NJ + j];
          xi += v * w[j];
          kk += v * v;
        }
        kk = Math.sqrt(kk);
        out.xi[c * NC + i] = xi;
        if (Math.abs(xi) <= tol * kk) {
          rolls = true;
          sgn[i] = 0;
        } else {
          sgn[i] = xi > 0 ? 1 : -1;
          if (xi > 0) pattern |= 1 << i;
        }
        margin = Math.min(margin, Math.asin(Math.min(1, kk > 0 ? Math.abs(xi) / kk : 0)) / DEG);
      }
      out.mu_max[c] = rolls ? 0 : X.mm[c * NP + pattern];
      out.margin[c] = rolls ? 0 : margin;
      for (let i = 0; i < NC; i++) {
        const f = mu * r[i] * sgn[i], col = new Array(3);
        for (let row = 0; row < 3; row++) {
          const e = (c * 3 + row) * NC + i;
          col[row] = X.wn[e] - f * X.wt[e];
        }
        cols[i] = col;
      }
      const beta = det3(cols[0], cols[1], cols[2]);
      for (let i = 0; i < NC; i++) {
        const m = cols.slice();
        m[i] = mg;
        const cn = det3(m[0], m[1], m[2]) / beta;
        out.cn[c * NC + i] = cn;
        out.ct[c * NC + i] = mu === 0 ? 0 : -mu * r[i] * sgn[i] * cn;
      }
      for (let j = 0; j < NJ; j++) {
        let t = X.tau0[c * NJ + j];
        for (let i = 0; i < NC; i++) {
          const e = (c * NJ + j) * NC + i;
          t += X.tauN[e] * out.cn[c * NC + i] + X.tauT[e] * out.ct[c * NC + i];
        }
        out.tau[c * NJ + j] = t;
      }
    }
    X.cache = out;
    return out;
  }

  // the contact-mode layer (optional): per sheet the mode-map value of each cell, its
  // category (colour, legend entry) and the consistent modes of the ambiguous cells
  const MODE_KEY = "contact_mode", MM = D.mode_map || null;
  const MODE_CAT = {};  // mode-map value -> category index
  if (MM !== null) {
    MM.categories.forEach(function (cat, k) {
      cat.values.forEach(function (v) { MODE_CAT[v] = k; });
    });
    for (const name of Object.keys(MM.sheets)) {
      const src = MM.sheets[name], b = bytes(src.mode);
      const cells = new Uint32Array(bytes(src.ambiguous_cells).slice().buffer);
      const sets = new Uint16Array(bytes(src.ambiguous_set).slice().buffer);
      const amb = new Map();
      for (let k = 0; k < cells.length; k++) amb.set(cells[k], sets[k]);
      SHEETS[name].mode = new Int8Array(b.buffer, b.byteOffset, b.byteLength);
      SHEETS[name].ambiguous = amb;
    }
  }
  // the formations layer (optional): per sheet the first valid formation of each cell
  // (its position in FD.formations, 255: none) and each formation's valid cells as bits
  const FORM_KEY = "formations", FD = D.formations || null;
  if (FD !== null) {
    for (const name of Object.keys(FD.sheets)) {
      const src = FD.sheets[name];
      SHEETS[name].ftop = bytes(src.top);
      SHEETS[name].fvalid = src.valid.map(function (b) { return b === null ? null : bytes(b); });
    }
  }
  const TRANSITION_COLOUR = FD !== null ? FD.transition_colour : "#b2182b";
  // the formations valid at a cell (positions in FD.formations)
  function formationsAt(sheet, c) {
    const out = [];
    SHEETS[sheet].fvalid.forEach(function (bits, n) {
      if (bits !== null && ((bits[c >> 3] >> (c & 7)) & 1)) out.push(n);
    });
    return out;
  }
  function formationName(n) {
    const f = FD.formations[n];
    return f.label + (f.own ? " (the scene's)" : "");
  }
  function formationsText(sheet, c) {
    const at = formationsAt(sheet, c);
    if (!at.length) return "no formation valid";
    return (at.length > 1 ? "valid formations " : "valid formation ") +
      at.map(formationName).join(", ");
  }
  const INTERCELL = D.paths.some(function (P) { return P.kind === "intercell"; });

  // a cell's mode in words: its code and what it means, contact by contact
  function modeText(sheet, c) {
    const S = SHEETS[sheet], v = S.mode[c], cat = MM.categories[MODE_CAT[v]];
    if (v === -2) {
      const set = MM.ambiguous_sets[S.ambiguous.get(c)];
      return "mode ambiguous: " + (set ? set.join(" or ") : "several") + " (" + cat.meaning + ")";
    }
    if (v === -1 || v === -3) return "mode " + cat.code + ": " + cat.meaning;
    const code = cat.code === "other" ? codeOf(v) : cat.code;
    return "mode " + code + (cat.code === "other" ? " (one of the rarer modes)" : "") + ": " +
      modeMeaning(code);
  }
  function codeOf(v) {
    let out = "";
    for (let k = 0; k < MM.contact_links.length; k++) out += MM.letter_order[(v >> (2 * k)) & 3];
    return out;
  }
  function modeMeaning(code) {
    return code.split("").map(function (ch, k) {
      return (k + 1) + " " + MM.contact_links[k] + " " + MM.letters[ch];
    }).join(", ");
  }
  function modeCode(sheet, c) {  // short: for the readout
    const S = SHEETS[sheet], v = S.mode[c];
    if (v >= 0) return codeOf(v);
    if (v === -2) {
      const set = MM.ambiguous_sets[S.ambiguous.get(c)];
      return "ambiguous" + (set ? " (" + set.join(", ") + ")" : "");
    }
    return MM.categories[MODE_CAT[v]].code;
  }

  function trimZeros(m) {
    return m.indexOf(".") < 0 ? m : m.replace(/0+$/, "").replace(/\.$/, "");
  }
  function fmt(x, digits) {
    if (x === null || x === undefined || Number.isNaN(x)) return "\u2013";
    if (x === Infinity) return "unbounded";
    if (x === -Infinity) return "-inf";
    const s = Number(x).toPrecision(digits || 4), e = s.indexOf("e");
    return e < 0 ? trimZeros(s) : trimZeros(s.slice(0, e)) + s.slice(e);
  }

  // One configuration: {source, sheet, theta, label, pose|null, cn, ct, mu_max, margin, tau}
  function cellState(sheet, i, j) {
    const S = SHEETS[sheet], c = i * N2 + j, p = S.slot[c];
    const st = { source: "cell", sheet: sheet, i: i, j: j, theta: [T1[i], T2[j]],
      label: S.label[c], pose: null, cn: [], ct: [], mu_max: NaN, margin: NaN, tau: [] };
    if (MM !== null) st.mode = modeCode(sheet, c);
    if (FD !== null) {
      st.formation = formationsAt(sheet, c).map(function (n) {
        return FD.formations[n].label;
      }).join(", ") || "none valid";
    }
    if (p < 0) return st;
    const v = S.v;
    st.pose = [v.pose[3 * p], v.pose[3 * p + 1], v.pose[3 * p + 2]];
    for (let k = 0; k < NC; k++) {
      st.cn.push(v.normal_forces[NC * p + k]);
      st.ct.push(v.tangential_forces === null ? 0 : v.tangential_forces[NC * p + k]);
    }
    for (let k = 0; k < NJ; k++) st.tau.push(v.joint_torques[NJ * p + k]);
    st.mu_max = v.mu_max[p];
    st.margin = v.velocity_margin_deg[p];
    st.xi = null;
    st.mu = CTRL.mu;
    const q = S.dir === null ? -1 : S.dir.slot[c];
    if (q >= 0) {  // a direction cell: xi always, the rest when not at the maps' state
      const R = dirValues(sheet);
      st.xi = Array.from(R.xi.subarray(NC * q, NC * q + NC));
      if (!atMaps()) {
        st.computed = true;
        st.mu = state.mu;
        st.mu_max = R.mu_max[q];
        st.margin = R.margin[q];
        st.cn = Array.from(R.cn.subarray(NC * q, NC * q + NC));
        st.ct = Array.from(R.ct.subarray(NC * q, NC * q + NC));
        st.tau = Array.from(R.tau.subarray(NJ * q, NJ * q + NJ));
      }
    } else if (!atMaps()) {
      st.outside = true;  // the page has only the maps' values here
    }
    return st;
  }
  function nullInf(x) { return x === null ? Infinity : x; }
  function pathState(pi, k) {
    const P = D.paths[pi];
    const st = { source: "path", path: pi, waypoint: k, sheet: P.sheet, theta: P.theta_deg[k],
      label: 4, pose: P.pose[k], cn: P.normal_forces[k], ct: P.tangential_forces[k],
      mu_max: nullInf(P.mu_max[k]), margin: P.velocity_margin_deg[k], tau: P.joint_torques[k] };
    if (P.kind === "intercell") {  // the waypoint's segment: its formation and sheet
      const seg = P.segments[P.segment[k]];
      st.sheet = seg.sheet;
      st.vertices = seg.vertices;
      st.formation = P.formation_labels[k];
      st.flush = null;
      st.rolling = null;
      P.transitions.forEach(function (t) {
        if (t.waypoint === k) st.flush = t;
        // "rolling onto ..." on the waypoints next to a transition too
        if (Math.abs(t.waypoint - k) <= 2) st.rolling = t;
      });
    }
    return st;
  }
  // a quantity map's value at a cell: the maps' (at their mu and direction), or the
  // state's recomputed one (R: dirValues of the sheet, or null at the maps' state)
  function cellValue(sheet, key, c, R) {
    const S = SHEETS[sheet], m = MAPS[key];
    if (key === "label") return S.label[c];
    const p = S.slot[c];
    if (p < 0) return NaN;
    const q = R && m.depends ? S.dir.slot[c] : -1;
    if (q >= 0) {
      if (m.field === "mu_max") return R.mu_max[q];
      if (m.field === "velocity_margin_deg") return R.margin[q];
      if (m.field === "normal_forces") return R.cn[NC * q + m.index];
      if (m.field === "joint_torques") return R.tau[NJ * q + m.index];
    }
    const arr = S.v[m.field];
    const width = m.index === null ? 1 : (m.field === "joint_torques" ? NJ : NC);
    return arr[width * p + (m.index === null ? 0 : m.index)];
  }
  // colour ranges as data.py's _colour_range (numpy's linear percentiles), over the
  // values shown; on a log scale over the positive ones, as log10
  function percentile(a, p) {  // a sorted
    const pos = p / 100 * (a.length - 1), lo = Math.floor(pos), hi = Math.ceil(pos);
    return a[lo] + (a[hi] - a[lo]) * (pos - lo);
  }
  function colourRange(vals, m, scale) {
    const a = Float64Array.from(vals).sort(), P = CTRL.percentiles;
    if (scale === "log") {
      const pos = a.filter(function (v) { return v > 0; });
      if (!pos.length) return null;
      let lo = Math.log10(percentile(pos, m.zero_floor ? P.log_floor : P.robust[0]));
      let hi = Math.log10(percentile(pos, m.zero_floor ? P.top : P.robust[1]));
      if (!(hi > lo)) { lo -= 0.5; hi += 0.5; }
      return { zmin: lo, zmax: hi, colourscale: "sequential", log: true };
    }
    let lo, hi;
    if (!a.length) {
      lo = 0; hi = 1;
    } else if (m.zero_floor) {
      lo = 0; hi = percentile(a, P.top);
    } else {
      lo = percentile(a, P.robust[0]); hi = percentile(a, P.robust[1]);
    }
    const diverging = m.signed && lo < 0 && 0 < hi;
    if (diverging) { const x = Math.max(-lo, hi); lo = -x; hi = x; }
    if (!(hi > lo)) { const pad = Math.abs(hi) * 0.05 || 1; lo -= pad; hi += pad; }
    return { zmin: lo, zmax: hi, colourscale: diverging ? "diverging" : "sequential" };
  }
  // colour bar ticks of a log scale: 1, 2, 5 times the powers of ten in the range
  function logTicks(lo, hi) {
    function ticks(mult) {
      const out = [];
      for (let e = Math.floor(lo) - 1; e <= Math.ceil(hi); e++) {
        mult.forEach(function (k) {
          const v = k * Math.pow(10, e), l = Math.log10(v);
          if (l >= lo - 1e-9 && l <= hi + 1e-9) out.push(v);
        });
      }
      return out;
    }
    let vals = ticks([1, 2, 5]);
    if (vals.length < 3) vals = ticks([1, 2, 3, 4, 5, 6, 7, 8, 9]);
    return { tickvals: vals.map(Math.log10), ticktext: vals.map(function (v) { return fmt(v, 3); }) };
  }

  // ---- geometry (drawing only: the mechanics come precomputed) ------------------------
  function J(a) { return [-a[1], a[0]]; }
  function geometry(st) {
    const th = st.theta.map(function (t) { return t * DEG; });
    const dirs = th.map(function (t) { return [Math.cos(t), Math.sin(t)]; });
    const tips = G.fingers.map(function (f, j) {
      return [f.joint[0] + f.length * dirs[j][0], f.joint[1] + f.length * dirs[j][1]];
    });
    const out = { dirs: dirs, tips: tips, world: null, com: null, contacts: [], normals: [] };
    if (st.pose === null) return out;
    const c = Math.cos(st.pose[2] * DEG), s = Math.sin(st.pose[2] * DEG);
    out.com = [st.pose[0], st.pose[1]];
    out.world = G.object_offsets.map(function (o) {
      return [st.pose[0] + c * o[0] - s * o[1], st.pose[1] + s * o[0] + c * o[1]];
    });
    const pu = [G.palm.end[0] - G.palm.start[0], G.palm.end[1] - G.palm.start[1]];
    const pl = Math.hypot(pu[0], pu[1]);
    const vx = st.vertices || G.contacts.map(function (ct) { return ct.vertex; });
    out.vertices = vx;
    out.flush = null;
    if (st.flush) {  // at a transition both vertices of the edge touch the link
      const e = st.flush.edge;
      out.flush = { contact: st.flush.contact, ends: [out.world[e[0]], out.world[e[1]]],
        edge: e };
    }
    for (const ct of G.contacts) {
      let n;
      if (ct.finger < 0) {
        n = J([pu[0] / pl, pu[1] / pl]).map(function (x) { return G.palm.side * x; });
      } else {
        n = J(dirs[ct.finger]).map(function (x) { return G.fingers[ct.finger].side * x; });
      }
      out.contacts.push(out.world[vx[out.normals.length]]);
      out.normals.push(n);
    }
    return out;
  }

  // ---- the hand drawing ---------------------------------------------------------------
  const SCALE = 1 / D.force_scale.force_per_unit;   // length per unit force
  const SIZE = D.view.size;
  // an arrow is a trace (so that the plot area clips it): a line and an arrow head
  // turned along it, ending at ``head``; arrows longer than the cap are shortened, dotted
  function forceArrow(head, f, colour, text) {
    let fx = SCALE * f[0], fy = SCALE * f[1];
    const len = Math.hypot(fx, fy);
    if (!(len > 1e-9 * SIZE)) return [];
    let capped = false;
    if (len > D.force_scale.arrow_cap) {
      fx *= D.force_scale.arrow_cap / len; fy *= D.force_scale.arrow_cap / len; capped = true;
    }
    const mag = Math.hypot(f[0], f[1]);
    return [{ x: [head[0] - fx, head[0]],
      y: [head[1] - fy, head[1]], mode: "lines+markers", showlegend: false,
      line: { color: colour, width: 3, dash: capped ? "dot" : "solid" },
      opacity: 1, marker: { symbol: "arrow", size: [0, 15], angleref: "previous", standoff: 7,
        color: colour, opacity: 1, line: { width: 0 } },
      hovertemplate: text + ": |f| = " + fmt(mag) + " N" + (capped ? " (arrow shortened)" : "") +
        "<extra></extra>", name: text }];
  }
  function labelName(code) { return code + " " + D.label_names[String(code)]; }
  function stateTitle(st) {
    const th = "\u03b8 = (" + st.theta[0].toFixed(2) + ", " + st.theta[1].toFixed(2) + ")\u00b0";
    if (st.source === "path") {
      const P = D.paths[st.path];
      if (P.kind !== "intercell") {
        return th + ", sheet " + st.sheet + ": " + P.objective + " path, waypoint " +
          (st.waypoint + 1) + " of " + P.n_waypoints;
      }
      let text = th + ", sheet " + st.sheet + ": formation " + st.formation.replace("|", " | ") +
        ", waypoint " + (st.waypoint + 1) + "/" + P.n_waypoints;
      if (st.rolling) {
        text += "<br><b style='color:" + TRANSITION_COLOUR + "'>" + st.rolling.text +
          (st.flush ? " (edge " + (st.flush.edge[0] + 1) + "-" + (st.flush.edge[1] + 1) +
            " flush: both vertices touch)" : "") + "</b>";
      }
      return text;
    }
    if (st.pose === null) return th + ": no pose on sheet " + st.sheet;
    return th + ", sheet " + st.sheet + ": label " + labelName(st.label);
  }
  // finger labels: away from the other finger's, but never out of the drawing
  function tipAnchor(g, j, meanTip) {
    let a = NJ > 1 ? (g.tips[j][0] < meanTip ? "right" : "left") :
      (g.dirs[j][0] > 0.35 ? "left" : (g.dirs[j][0] < -0.35 ? "right" : "center"));
    const x0 = D.view.x[0], x1 = D.view.x[1], edge = 0.2 * (x1 - x0);
    if (a === "right" && g.tips[j][0] - x0 < edge) a = "left";
    if (a === "left" && x1 - g.tips[j][0] < edge) a = "right";
    return a;
  }
  // forces and torques are those of the 3S mode at mu: not physical where mu > mu_max
  function frictionWarning(st) {
    const mu = st.source === "path" ? D.paths[st.path].mu : (st.mu !== undefined ? st.mu : D.mu);
    if (!(mu > 0 && st.pose !== null && st.mu_max < mu)) return "";
    return "<br><span style='font-size:12px;color:#b00000'>mu = " + fmt(mu) + " > mu_max = " +
      fmt(st.mu_max, 3) + " here: forces beyond the friction bound</span>";
  }
  function drawHand(st) {
    const g = geometry(st), C = D.colours, traces = [], ann = [];
    const palm = G.palm;
    traces.push({ x: [palm.start[0], palm.end[0]], y: [palm.start[1], palm.end[1]], mode: "lines",
      line: { color: C.hand, width: 9 }, name: "palm", hoverinfo: "name", showlegend: false });
    const meanTip = g.tips.reduce(function (a, p) { return a + p[0]; }, 0) / NJ;
    G.fingers.forEach(function (f, j) {
      traces.push({ x: [f.joint[0], g.tips[j][0]], y: [f.joint[1], g.tips[j][1]], mode: "lines",
        line: { color: C.hand, width: 6 }, name: f.name, showlegend: false,
        hovertemplate: f.name + ": \u03b8" + (j + 1) + " = " + st.theta[j].toFixed(2) +
          "\u00b0<extra></extra>" });
      ann.push({ x: g.tips[j][0], y: g.tips[j][1], text: f.name + "<br>\u03b8" + (j + 1) + " = " +
        st.theta[j].toFixed(1) + "\u00b0", showarrow: false, font: { size: 12 },
        xanchor: tipAnchor(g, j, meanTip),
        yanchor: g.dirs[j][1] > 0.35 ? "bottom" : (g.dirs[j][1] < -0.35 ? "top" : "middle") });
    });
    traces.push({ x: G.fingers.map(function (f) { return f.joint[0]; }),
      y: G.fingers.map(function (f) { return f.joint[1]; }), mode: "markers",
      marker: { size: 12, color: "white", line: { color: C.hand, width: 2.5 } },
      name: "joints", hoverinfo: "name", showlegend: false });
    {  // the palm's name near its start, on its back (away from the object)
      const pu = [palm.end[0] - palm.start[0], palm.end[1] - palm.start[1]];
      const pl = Math.hypot(pu[0], pu[1]), back = [palm.side * pu[1] / pl, -palm.side * pu[0] / pl];
      ann.push({ x: palm.start[0] + 0.15 * pu[0] + 0.1 * SIZE * back[0],
        y: palm.start[1] + 0.15 * pu[1] + 0.1 * SIZE * back[1], text: "palm", showarrow: false,
        font: { size: 12 } });
    }
    if (g.world !== null) {
      const xs = g.world.map(function (p) { return p[0]; });
      const ys = g.world.map(function (p) { return p[1]; });
      traces.push({ x: xs.concat([xs[0]]), y: ys.concat([ys[0]]), mode: "lines", fill: "toself",
        fillcolor: C.object, line: { color: "black", width: 2 }, name: "object",
        hoverinfo: "skip", showlegend: false });
      traces.push({ x: [g.com[0]], y: [g.com[1]], mode: "markers",
        marker: { size: 11, color: "white", symbol: "circle-cross",
          line: { color: "black", width: 2 } },
        name: "centre of mass", showlegend: false,
        hovertemplate: "centre of mass (" + fmt(g.com[0]) + ", " + fmt(g.com[1]) + "), \u03c6 = " +
          fmt(st.pose[2]) + "\u00b0<extra></extra>" });
      const contactText = G.contacts.map(function (ct, k) {
        const name = st.vertices ? "vertex " + (g.vertices[k] + 1) + " on " + ct.link : ct.name;
        return "contact " + (k + 1) + ": " + name + "<br>c_n = " + fmt(st.cn[k]) + " N, c_t = " +
          fmt(st.ct[k]) + " N";
      });
      if (g.flush !== null) {  // the edge lying flush on the link, both ends touching
        const e = g.flush.ends;
        traces.push({ x: [e[0][0], e[1][0]], y: [e[0][1], e[1][1]], mode: "lines+markers",
          line: { color: TRANSITION_COLOUR, width: 7 },
          marker: { size: 9, color: TRANSITION_COLOUR }, showlegend: false,
          name: "flush edge", hovertemplate: st.flush.text + ": edge " +
            (g.flush.edge[0] + 1) + "-" + (g.flush.edge[1] + 1) + " flush on " + st.flush.link +
            "<extra></extra>" });
      }
      traces.push({ x: g.contacts.map(function (p) { return p[0]; }),
        y: g.contacts.map(function (p) { return p[1]; }), mode: "markers",
        marker: { size: 8, color: "black" }, name: "contacts", showlegend: false,
        text: contactText, hovertemplate: "%{text}<extra></extra>" });
      // vertex numbers: outward from the centre of mass; beside the link at contacts
      const pos = g.world.map(function (p) {
        const d = [p[0] - g.com[0], p[1] - g.com[1]], l = Math.hypot(d[0], d[1]) || 1;
        return [p[0] + 0.06 * SIZE * d[0] / l, p[1] + 0.06 * SIZE * d[1] / l];
      });
      G.contacts.forEach(function (ct, k) {
        const v = g.world[g.vertices[k]], n = g.normals[k], u = [n[1], -n[0]];
        const f = [st.cn[k] * n[0] - st.ct[k] * n[1], st.cn[k] * n[1] + st.ct[k] * n[0]];
        let along = f[0] * u[0] + f[1] * u[1];
        if (Math.abs(along) <= 1e-9 * (Math.hypot(f[0], f[1]) + 1)) {
          along = (v[0] - g.com[0]) * u[0] + (v[1] - g.com[1]) * u[1];
        }
        const side = along >= 0 ? 1 : -1;
        const d = [0.75 * side * u[0] - 0.65 * n[0], 0.75 * side * u[1] - 0.65 * n[1]];
        const l = Math.hypot(d[0], d[1]);
        pos[g.vertices[k]] = [v[0] + 0.07 * SIZE * d[0] / l, v[1] + 0.07 * SIZE * d[1] / l];
      });
      pos.forEach(function (p, k) {
        ann.push({ x: p[0], y: p[1], text: "<b>" + (k + 1) + "</b>", showarrow: false,
          font: { size: 13 }, bgcolor: "rgba(255,255,255,0.8)" });
      });
      G.contacts.forEach(function (ct, k) {
        const n = g.normals[k], t = J(n);
        const f = [st.cn[k] * n[0] + st.ct[k] * t[0], st.cn[k] * n[1] + st.ct[k] * t[1]];
        forceArrow(g.contacts[k], f, C.force, "force at contact " + (k + 1)).forEach(function (a) {
          traces.push(a);
        });
      });
      forceArrow(g.com, G.weight, C.weight, "weight").forEach(function (a) { traces.push(a); });
    }
    // legend entries (empty traces) for the arrows
    traces.push({ x: [null], y: [null], mode: "lines", line: { color: C.force, width: 3 },
      name: "contact force on the object", showlegend: g.world !== null });
    traces.push({ x: [null], y: [null], mode: "lines", line: { color: C.weight, width: 3 },
      name: "weight", showlegend: g.world !== null });
    const layout = {
      title: { text: stateTitle(st) + "<br><span style='font-size:12px'>arrows: 1 length unit = " +
        fmt(D.force_scale.force_per_unit) + " N" +
        (st.source === "path" ? ", forces of the path (direction of motion)" : "") +
        (st.computed ? ", forces at mu = " + fmt(st.mu) + ", joint velocity (" +
          fmt(state.w[0], 3) + ", " + fmt(state.w[1], 3) + ")" : "") +
        (st.outside ? ",<br>forces at the maps' mu and direction (others: near the valid " +
          "region only)" : "") +
        "</span>" + frictionWarning(st), font: { size: 14 } },
      margin: { l: 50, r: 20, t: st.rolling ? 100 : 80, b: 45 },
      xaxis: { range: D.view.x, constrain: "domain", zeroline: false, title: { text: "x" } },
      yaxis: { range: D.view.y, scaleanchor: "x", scaleratio: 1, constrain: "domain",
        zeroline: false, title: { text: "y" } },
      annotations: ann, hovermode: "closest", dragmode: "pan",
      legend: { orientation: "h", x: 0, y: -0.08, font: { size: 12 } },
      plot_bgcolor: "white", uirevision: "hand"
    };
    Plotly.react(handDiv, traces, layout, CONFIG);
    handDiv.dataset.theta = st.theta[0].toFixed(3) + "," + st.theta[1].toFixed(3);
    handDiv.dataset.sheet = st.sheet;
    handDiv.dataset.label = String(st.label);
    handDiv.dataset.source = st.source;
    handDiv.dataset.hasPose = st.pose === null ? "0" : "1";
    handDiv.dataset.contacts = g.vertices ?
      g.vertices.map(function (v) { return v + 1; }).join(",") : "";
    handDiv.dataset.flush = g.flush ? (g.flush.edge[0] + 1) + "-" + (g.flush.edge[1] + 1) : "";
  }

  // ---- readout ------------------------------------------------------------------------
  const ROWS = [["source", ""], ["\u03b8 (deg)", ""], ["sheet", ""], ["label", ""],
    ["object x", ""], ["object y", ""], ["object \u03c6 (\u00b0)", ""], ["mu_max", ""],
    ["velocity margin (\u00b0)", ""], ["\u03be, unit joint velocity", ""]];
  if (MM !== null) ROWS.push(["contact mode (mu = " + MM.friction_text + ")", ""]);
  if (FD !== null || INTERCELL) ROWS.push(["contact formation", ""]);
  // with other formations the contact on a link changes vertex: name the link only
  G.contacts.forEach(function (ct, k) {
    const name = FD !== null || INTERCELL ? ct.link : ct.name;
    ROWS.push(["c_n," + (k + 1) + " " + name + " (N)", ""]);
  });
  G.contacts.forEach(function (ct, k) { ROWS.push(["c_t," + (k + 1) + " (N)", ""]); });
  G.fingers.forEach(function (f, j) {
    ROWS.push(["\u03c4_" + (j + 1) + " " + f.name + " (N m)", ""]);
  });
  const tbody = document.querySelector("#readout tbody");
  ROWS.forEach(function (r) {
    const tr = document.createElement("tr");
    tr.innerHTML = "<td></td><td></td><td></td>";
    tr.children[0].textContent = r[0];
    tbody.appendChild(tr);
  });
  function readout(st, column) {
    const vals = [
      st.source === "path" ? D.paths[st.path].objective + " path, waypoint " + (st.waypoint + 1) :
        "cell (" + (st.i + 1) + ", " + (st.j + 1) + ")" + (st.computed ? ", mu = " +
          fmt(st.mu) + ", w = (" + fmt(state.w[0], 3) + ", " + fmt(state.w[1], 3) + ")" :
          (st.outside ? ": the maps' mu and direction" : "")),
      st.theta[0].toFixed(2) + ", " + st.theta[1].toFixed(2), st.sheet, labelName(st.label),
      st.pose === null ? "no pose" : fmt(st.pose[0]), st.pose === null ? "\u2013" : fmt(st.pose[1]),
      st.pose === null ? "\u2013" : fmt(st.pose[2]),
      fmt(st.mu_max), fmt(st.margin),
      st.xi ? st.xi.map(function (x) { return fmt(x, 3); }).join(", ") : "\u2013"];
    if (MM !== null) vals.push(st.source === "cell" ? st.mode : "\u2013");
    if (FD !== null || INTERCELL) {
      vals.push(st.formation !== undefined ? st.formation.replace("|", " | ") :
        (st.source === "path" ? D.geometry.contacts.map(function (ct) {
          return ct.vertex + 1;
        }).join("-") : "\u2013"));
    }
    for (let k = 0; k < NC; k++) vals.push(st.pose === null ? "\u2013" : fmt(st.cn[k]));
    for (let k = 0; k < NC; k++) vals.push(st.pose === null ? "\u2013" : fmt(st.ct[k]));
    for (let k = 0; k < NJ; k++) vals.push(st.pose === null ? "\u2013" : fmt(st.tau[k]));
    vals.forEach(function (v, r) { tbody.children[r].children[column].textContent = v; });
  }

  // ---- the map ------------------------------------------------------------------------
  let currentSheet = D.initial_sheet, currentMap = D.initial_map, drawn = null;
  let currentPath = 0, playing = null;

  // a map's heatmap arrays (z[j][i] at (T1[i], T2[j])), hover texts and, for the quantity
  // maps, the colour range and the cells drawn over it (unbounded, <= 0 on a log scale);
  // one cached version per map: that of the current state and scale
  function zFor(sheet, key) {
    const S = SHEETS[sheet], m = MAPS[key];
    const R = m.depends && !atMaps() && S.dir !== null ? dirValues(sheet) : null;
    const tag = (m.depends ? stateKey() : "") + "|" + (m.field ? state.scale : "");
    if (S.z[key] && S.z[key].tag === tag) return S.z[key];
    const z = [], text = [], inf = [], npos = [], shownVals = [];
    let anyInf = false, anyNonPos = false;
    const log = m.field !== undefined && state.scale === "log";
    const names = {};  // one string per label (most cells share it)
    for (let j = 0; j < N2; j++) {
      const row = new Array(N1), trow = new Array(N1), irow = new Array(N1);
      const nrow = log ? new Array(N1).fill(null) : null;
      for (let i = 0; i < N1; i++) {
        const c = i * N2 + j, lab = S.label[c], pose = S.hasPose[c] === 1;
        const nk = lab * 2 + (pose ? 1 : 0);
        let t = names[nk] || (names[nk] = "label " + labelName(lab) + (pose ? "" : " (no pose)"));
        if (key === "label") {
          row[i] = pose ? lab : 0;
        } else if (key === MODE_KEY) {
          row[i] = MODE_CAT[S.mode[c]];
          t += "<br>" + modeText(sheet, c);
        } else if (key === FORM_KEY) {
          row[i] = S.ftop[c] === FD.no_formation ? null : S.ftop[c];
          t += "<br>" + formationsText(sheet, c);
        } else {
          const v = cellValue(sheet, key, c, R);
          const shown = lab === 4 && Number.isFinite(v);
          row[i] = shown ? v : null;
          if (shown) shownVals.push(v);
          irow[i] = lab === 4 && v === Infinity ? 1 : null;
          if (irow[i] !== null) anyInf = true;
          if (pose) {
            const outside = R !== null && S.dir.slot[c] < 0;
            t += "<br>" + m.short + " = " + fmt(v) + (m.unit ? " " + m.unit : "") +
              (outside ? " (the maps' mu and direction)" : "");
          }
          if (log && shown && !(v > 0)) { nrow[i] = 1; row[i] = null; anyNonPos = true; }
        }
        trow[i] = t;
      }
      z.push(row); text.push(trow); inf.push(irow);
      if (log) npos.push(nrow);
    }
    let range = null, logOk = false;
    if (m.field !== undefined) {
      if (log) {
        range = colourRange(shownVals, m, "log");
        logOk = range !== null;
        if (logOk) {
          z.forEach(function (row) {
            for (let i = 0; i < N1; i++) if (row[i] !== null) row[i] = Math.log10(row[i]);
          });
        }
      }
      if (!logOk) {
        if (log) {  // nothing positive: linear after all, the cells <= 0 drawn as values
          z.forEach(function (row, j) {
            for (let i = 0; i < N1; i++) if (npos[j][i] === 1) row[i] = cellValue(sheet, key, i * N2 + j, R);
          });
          anyNonPos = false;
        }
        range = R === null ? S.ranges[key] : colourRange(shownVals, m, "linear");
      }
    }
    S.z[key] = { tag: tag, z: z, text: text, inf: anyInf ? inf : null,
      npos: anyNonPos ? npos : null, range: range, log: logOk, n: shownVals.length };
    return S.z[key];
  }
  // the mode layer of a sheet: the heatmap's colours and legend (each category a flat
  // band, with its share of the cells that have a pose), the valid region's outline, and
  // the title naming the friction, the joint velocity and the letters
  function modeLayer(sheet) {
    const cats = MM.categories, K = cats.length, scale = [];
    cats.forEach(function (cat, k) {
      scale.push([k / K, cat.colour]);
      scale.push([(k + 1) / K, cat.colour]);
    });
    let withPose = 0;
    cats.forEach(function (cat) { if (cat.code !== "no pose") withPose += cat.counts[sheet]; });
    const ticktext = cats.map(function (cat) {
      if (cat.code === "no pose") return "no pose";
      const share = withPose ? 100 * cat.counts[sheet] / withPose : 0;
      const text = share >= 0.1 ? share.toFixed(1) : fmt(share, 1);  // no "<": markup
      return cat.code + " (" + text + " %)";
    });
    const S = SHEETS[sheet], valid = [];
    let anyValid = false;
    for (let j = 0; j < N2; j++) {
      const row = new Array(N1);
      for (let i = 0; i < N1; i++) {
        row[i] = S.label[i * N2 + j] === 4 ? 1 : 0;
        if (row[i]) anyValid = true;
      }
      valid.push(row);
    }
    const letters = MM.letter_order.split("").map(function (ch) {
      return ch + " " + MM.letters[ch].replace(/^slides along/, ch === "+" ? "slides along" : "along");
    }).join(", ");
    const w = MM.joint_velocity, above = MM.above_mu_max[sheet], mu = MM.friction_text;
    let note = "";
    if (above !== null && above !== undefined) {
      const where = above === 1 ? "every valid cell" :
        fmt(Math.min(99.9, 100 * above), 3) + " % of the valid cells";
      note = above > 0 ? "mu = " + mu + " > mu_max at " + where +
        " (outlined): beyond the friction bound" :
        "mu = " + mu + " \u2264 mu_max at every valid cell (outlined)";
    }
    return {
      heatmap: { zmin: -0.5, zmax: K - 0.5, colorscale: scale,
        colorbar: { tickvals: cats.map(function (c, k) { return k; }), ticktext: ticktext,
          title: { text: "mode" }, tickfont: { size: 11 } } },
      outline: { type: "contour", x: T1, y: T2, z: valid, showscale: false, hoverinfo: "skip",
        contours: { start: 0.5, end: 0.5, size: 1, coloring: "none" },
        line: { color: "black", width: 1.6, smoothing: 0 }, name: "valid region (label 4)",
        showlegend: anyValid, visible: anyValid },
      title: "sheet " + sheet + ": contact modes at mu = " + mu + ", joint velocity (" +
        fmt(w[0], 3) + ", " + fmt(w[1], 3) + ")<br><span style='font-size:12px'>" +
        (note ? note + "<br>" : "") + "one letter per contact, in order " +
        MM.contact_links.join(", ") + ":<br>" + letters + "</span>"
    };
  }
  // the formations layer of a sheet: a flat colour band per formation (legend: those
  // valid on the sheet, with their cells), the scene's own formation outlined, and the
  // valid parts of the edge-flush transitions
  function formationLayer(sheet) {
    const F = FD.formations, K = F.length, scale = [], S = SHEETS[sheet];
    F.forEach(function (f, n) {
      scale.push([n / K, f.colour]);
      scale.push([(n + 1) / K, f.colour]);
    });
    const ticks = [], ticktext = [];
    F.forEach(function (f, n) {
      if (!f.counts[sheet]) return;
      ticks.push(n);
      ticktext.push((f.own ? "<b>" + f.label + "</b> (scene's)" : f.label) + " (" +
        f.counts[sheet] + ")");
    });
    const extra = [];
    const own = F.findIndex(function (f) { return f.own; });
    if (own >= 0 && S.fvalid[own] !== null) {
      const bits = S.fvalid[own], z = [];
      for (let j = 0; j < N2; j++) {
        const row = new Array(N1);
        for (let i = 0; i < N1; i++) {
          const c = i * N2 + j;
          row[i] = (bits[c >> 3] >> (c & 7)) & 1;
        }
        z.push(row);
      }
      extra.push({ type: "contour", x: T1, y: T2, z: z, showscale: false, hoverinfo: "skip",
        contours: { start: 0.5, end: 0.5, size: 1, coloring: "none" },
        line: { color: "black", width: 2.2, smoothing: 0 },
        name: "the scene's formation " + FD.own + " (outlined)", showlegend: true });
    }
    let first = true;
    FD.transitions.forEach(function (t) {
      const pieces = t.pieces[sheet];
      if (!pieces || !pieces.length) return;
      const xs = [], ys = [];
      pieces.forEach(function (pc) {
        pc.forEach(function (q) { xs.push(q[0]); ys.push(q[1]); });
        xs.push(null); ys.push(null);
      });
      extra.push({ type: "scatter", x: xs, y: ys, mode: "lines+markers", connectgaps: false,
        line: { color: TRANSITION_COLOUR, width: 3.5 },
        marker: { size: 4, color: TRANSITION_COLOUR },
        name: "edge-flush transition (valid)", legendgroup: "transitions", showlegend: first,
        hovertemplate: t.text + "<br>\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0<extra></extra>" });
      first = false;
    });
    const none = S.fvalid.every(function (b) { return b === null; });
    return {
      heatmap: { zmin: -0.5, zmax: K - 0.5, colorscale: scale, showscale: ticks.length > 0,
        colorbar: { tickvals: ticks, ticktext: ticktext, title: { text: "formation" },
          tickfont: { size: 11 } } },
      extra: extra,
      title: "sheet " + sheet + ": contact formations (vertices on " +
        G.contacts.map(function (ct) { return ct.link; }).join(", ") + ")" +
        "<br><span style='font-size:12px'>" +
        (none ? "no formation is valid on this sheet" :
          "valid cells in each formation's colour (overlaps: the lowest listed;<br>hover for " +
          "all), the scene's " + FD.own + " outlined, transitions in red") + "</span>"
    };
  }
  // the waypoints lo..hi of a path as x, y arrays of its full length (null elsewhere), so
  // that a point's index in the trace is its waypoint
  function pathPart(P, lo, hi) {
    const xs = new Array(P.n_waypoints).fill(null), ys = new Array(P.n_waypoints).fill(null);
    for (let k = lo; k <= hi; k++) { xs[k] = P.theta_deg[k][0]; ys[k] = P.theta_deg[k][1]; }
    return [xs, ys];
  }
  function pathHover(P) {
    return P.mu_max.map(function (m, k) {
      return "waypoint " + (k + 1) + " of " + P.n_waypoints + "<br>mu_max along it = " +
        fmt(nullInf(m)) + (P.kind === "intercell" ? "<br>formation " +
          P.formation_labels[k].replace("|", " | ") : "");
    });
  }
  function intercellTraces(P, pi, out) {
    const stroke = D.path_strokes[pi % D.path_strokes.length] === "#ffffff" ? "#000000" :
      D.path_strokes[pi % D.path_strokes.length];
    const hover = pathHover(P);
    P.segments.forEach(function (seg) {
      if (seg.sheet !== currentSheet) return;
      const xy = pathPart(P, seg.start, seg.end);
      out.push({ x: xy[0], y: xy[1], mode: "lines", hoverinfo: "skip", showlegend: false,
        meta: pi, connectgaps: false, line: { color: stroke, width: 7 } });
      out.push({ x: xy[0], y: xy[1], mode: "lines", connectgaps: false,
        line: { color: seg.colour, width: 3.5 }, name: P.objective + " path in " + seg.formation,
        meta: pi, customdata: hover,
        hovertemplate: P.objective + " path, %{customdata}<br>\u03b8 = (%{x:.2f}, %{y:.2f})" +
          "\u00b0<extra></extra>" });
    });
    // the transition points: on the sheet of either segment they join
    const tx = new Array(P.n_waypoints).fill(null), ty = new Array(P.n_waypoints).fill(null);
    const ttext = new Array(P.n_waypoints).fill("");
    let any = false;
    P.transitions.forEach(function (t, n) {
      const a = P.segments[n], b = P.segments[n + 1];
      if (a.sheet !== currentSheet && b.sheet !== currentSheet) return;
      tx[t.waypoint] = P.theta_deg[t.waypoint][0];
      ty[t.waypoint] = P.theta_deg[t.waypoint][1];
      ttext[t.waypoint] = "transition " + (n + 1) + ": " + t.text + " (" + t.from + " \u2192 " +
        t.to + ")";
      any = true;
    });
    if (any) {
      out.push({ x: tx, y: ty, mode: "markers", meta: pi, text: ttext,
        marker: { size: 13, symbol: "diamond", color: TRANSITION_COLOUR,
          line: { color: "white", width: 2 } },
        name: P.label + ": transition", showlegend: false,
        hovertemplate: "%{text}<br>\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0<extra></extra>" });
    }
    const last = P.segments[P.segments.length - 1], n = P.n_waypoints;
    const ends = [];
    if (P.segments[0].sheet === currentSheet) ends.push(0);
    if (last.sheet === currentSheet) ends.push(n - 1);
    if (ends.length) {
      out.push({ x: ends.map(function (k) { return P.theta_deg[k][0]; }),
        y: ends.map(function (k) { return P.theta_deg[k][1]; }), mode: "markers+text",
        marker: { size: ends.map(function (k) { return k ? 15 : 11; }),
          symbol: ends.map(function (k) { return k ? "star" : "circle"; }),
          color: "white", line: { color: "black", width: 2 } },
        text: ends.map(function (k) { return k ? "G" : "I"; }),
        textposition: ends.map(function (k) { return k ? "top left" : "bottom right"; }),
        textfont: { size: 14, color: "black" }, hoverinfo: "skip", showlegend: false, meta: pi });
    }
  }
  function pathTraces() {
    const out = [];
    D.paths.forEach(function (P, pi) {
      if (P.kind === "intercell") { intercellTraces(P, pi, out); return; }
      if (P.sheet !== currentSheet) return;
      const xs = P.theta_deg.map(function (t) { return t[0]; });
      const ys = P.theta_deg.map(function (t) { return t[1]; });
      // the objective's colour of the static figures, else one of the page's own
      const colour = P.colour || D.path_colours[pi % D.path_colours.length];
      const under = P.stroke || D.path_strokes[pi % D.path_strokes.length];
      out.push({ x: xs, y: ys, mode: "lines", hoverinfo: "skip", showlegend: false, meta: pi,
        line: { color: under, width: 6.5 } });
      out.push({ x: xs, y: ys, mode: "lines", line: { color: colour, width: 3 }, name: P.label,
        meta: pi, customdata: P.mu_max.map(function (m, k) {
          return "waypoint " + (k + 1) + " of " + P.n_waypoints + "<br>mu_max along it = " +
            fmt(nullInf(m));
        }),
        hovertemplate: P.objective + " path, %{customdata}<br>\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0" +
          "<extra></extra>" });
      out.push({ x: [xs[0], xs[xs.length - 1]], y: [ys[0], ys[ys.length - 1]],
        mode: "markers+text", marker: { size: [11, 15], symbol: ["circle", "star"],
          color: "white", line: { color: "black", width: 2 } },
        text: ["I", "G"], textposition: ["bottom right", "top left"],
        textfont: { size: 14, color: "black" },
        hoverinfo: "skip", showlegend: false, meta: pi });
    });
    return out;
  }
  function markerShapes() {
    if (drawn === null || drawn.sheet !== currentSheet) return [];
    const base = { type: "circle", xref: "x", yref: "y", xsizemode: "pixel", ysizemode: "pixel",
      xanchor: drawn.theta[0], yanchor: drawn.theta[1] };
    const ring = { x0: -9, x1: 9, y0: -9, y1: 9 };
    return [Object.assign({}, base, ring, { line: { color: "white", width: 5 } }),
      Object.assign({}, base, ring, { line: { color: "black", width: 2.5 } })];
  }
  const HOVER = "\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0<br>%{text}<extra></extra>";
  // ---- overlays: the xi_i = 0 curves, the limit curves, the cells without a value ------
  function legendSquare(name, colour) {
    return { type: "scatter", x: [null], y: [null], mode: "markers", name: name,
      marker: { symbol: "square", size: 13, color: colour, line: { color: "#777", width: 1 } },
      hoverinfo: "skip", showlegend: true, legendgroup: "cells" };
  }
  function noPoseTrace(sheet) {  // the cells without a pose, in white (under the map)
    const S = SHEETS[sheet];
    if (!S.noPoseZ) {
      S.noPoseZ = [];
      for (let j = 0; j < N2; j++) {
        const row = new Array(N1);
        for (let i = 0; i < N1; i++) row[i] = S.hasPose[i * N2 + j] ? null : 1;
        S.noPoseZ.push(row);
      }
    }
    return { type: "heatmap", x: T1, y: T2, z: S.noPoseZ, zmin: 0, zmax: 1,
      colorscale: [[0, D.no_pose_colour], [1, D.no_pose_colour]], showscale: false,
      hoverinfo: "skip", name: "no pose" };
  }
  // marching squares on the direction cells: the segments where xi_k changes sign (each
  // crossing linear between two neighbouring cells), as x, y arrays with null breaks
  function zeroSegments(sheet, values, k) {
    const X = SHEETS[sheet].dir, xs = [], ys = [];
    const val = function (c) {
      const q = X.slot[c];
      return q < 0 ? NaN : values[NC * q + k];
    };
    let i0 = N1, i1 = -1, j0 = N2, j1 = -1;
    for (let n = 0; n < X.n; n++) {
      const c = X.cells[n], i = Math.floor(c / N2), j = c - i * N2;
      if (i < i0) i0 = i;
      if (i > i1) i1 = i;
      if (j < j0) j0 = j;
      if (j > j1) j1 = j;
    }
    function cross(va, vb, xa, ya, xb, yb) {
      const t = va / (va - vb);
      return [xa + t * (xb - xa), ya + t * (yb - ya)];
    }
    for (let i = i0; i < i1; i++) {
      for (let j = j0; j < j1; j++) {
        const a = val(i * N2 + j), b = val((i + 1) * N2 + j);
        const cc = val((i + 1) * N2 + j + 1), d = val(i * N2 + j + 1);
        if (!(Number.isFinite(a) && Number.isFinite(b) && Number.isFinite(cc) &&
          Number.isFinite(d))) continue;
        const sa = a > 0, sb = b > 0, sc = cc > 0, sd = d > 0;
        const x0 = T1[i], x1 = T1[i + 1], y0 = T2[j], y1 = T2[j + 1];
        const pts = [];  // bottom, right, top, left
        pts.push(sa !== sb ? cross(a, b, x0, y0, x1, y0) : null);
        pts.push(sb !== sc ? cross(b, cc, x1, y0, x1, y1) : null);
        pts.push(sd !== sc ? cross(d, cc, x0, y1, x1, y1) : null);
        pts.push(sa !== sd ? cross(a, d, x0, y0, x0, y1) : null);
        const on = pts.filter(function (p) { return p !== null; });
        let pairs = [];
        if (on.length === 2) {
          pairs = [[on[0], on[1]]];
        } else if (on.length === 4) {  // a saddle: the centre's sign decides
          const centre = (a + b + cc + d) / 4 > 0;
          pairs = centre === sa ? [[pts[0], pts[1]], [pts[2], pts[3]]] :
            [[pts[3], pts[0]], [pts[1], pts[2]]];
        }
        pairs.forEach(function (pq) {
          xs.push(pq[0][0], pq[1][0], null);
          ys.push(pq[0][1], pq[1][1], null);
        });
      }
    }
    return [xs, ys];
  }
  // a curve over a white halo (readable on any colour): the two traces, one legend entry
  // (its own group, so that a click on it hides this curve and its halo only)
  function withHalo(trace, group) {
    trace.legendgroup = group;
    const halo = { type: "scatter", x: trace.x, y: trace.y, mode: "lines", connectgaps: false,
      line: { color: "rgba(255,255,255,0.85)", width: trace.line.width + 2.5 },
      hoverinfo: "skip", showlegend: false, legendgroup: group, name: "" };
    return [halo, trace];
  }
  function contactName(k) { return "contact " + (k + 1) + " (" + G.contacts[k].link + ")"; }
  function rollingTraces(sheet) {
    const S = SHEETS[sheet];
    if (S.dir === null || !S.dir.n) return [];
    const key = stateKey();
    if (S.rolling && S.rolling.key === key) return S.rolling.traces;
    const R = dirValues(sheet), out = [];
    for (let k = 0; k < NC; k++) {
      const xy = zeroSegments(sheet, R.xi, k);
      if (!xy[0].length) continue;
      withHalo({ type: "scatter", x: xy[0], y: xy[1], mode: "lines", connectgaps: false,
        line: { color: D.curve_colours[k % D.curve_colours.length], width: 2.4, dash: "dash" },
        name: "\u03be" + (k + 1) + " = 0 (rolls on " + G.contacts[k].link + ")",
        hovertemplate: "\u03be" + (k + 1) + " = 0: " + contactName(k) + " rolls (mu_max = 0)" +
          "<br>\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0<extra></extra>" }, "rolling-" + k)
        .forEach(function (t) { out.push(t); });
    }
    S.rolling = { key: key, traces: out };
    return out;
  }
  const CURVE_STYLE = { fold: { width: 2.6, dash: "solid" }, flush_next: { width: 2.2, dash: "solid" },
    flush_prev: { width: 2.2, dash: "solid" }, link_start: { width: 2.2, dash: "dashdot" },
    link_end: { width: 2.2, dash: "dashdot" }, stability: { width: 2.6, dash: "dot" } };
  // a limit curve's legend name (short) and hover text (what it means)
  function curveName(cv) {
    if (cv.kind === "fold") return ["fold: det W_n = 0", "the fold: det W_n = 0, no pose beyond"];
    const k = cv.contact, ct = G.contacts[k], nv = G.object_offsets.length;
    const a = ct.vertex, finger = ct.finger >= 0;
    if (cv.kind === "flush_next" || cv.kind === "flush_prev") {
      const b = cv.kind === "flush_next" ? (a + 1) % nv : (a - 1 + nv) % nv;
      const name = "edge " + (a + 1) + "-" + (b + 1) + " flush on " + ct.link;
      return [name, name + ": vertex " + (b + 1) + " reaches the link (" +
        (cv.kind === "flush_next" ? "F_B2" : "F_B3") + " = 0, contact " + (k + 1) + ")"];
    }
    if (cv.kind === "link_start" || cv.kind === "link_end") {
      const end = cv.kind === "link_start" ? (finger ? "joint" : "start") : (finger ? "tip" : "end");
      const name = "vertex " + (a + 1) + " at " + ct.link + "'s " + end;
      return [name, name + " (contact " + (k + 1) + " at an end of its link)"];
    }
    return ["c_n," + (k + 1) + " = 0 (" + ct.link + ")", "c_n," + (k + 1) + " = 0: " + ct.link +
      "'s normal force is zero (frictionless): the edge of the unstable cells"];
  }
  function limitTraces(sheet, kinds) {
    const out = [];
    SHEETS[sheet].curves.forEach(function (cv) {
      if (kinds.indexOf(cv.kind) < 0) return;
      const xs = new Array(cv.xy.length / 2), ys = new Array(cv.xy.length / 2);
      for (let n = 0; n < xs.length; n++) {
        const x = cv.xy[2 * n], y = cv.xy[2 * n + 1];
        xs[n] = Number.isNaN(x) ? null : x;
        ys[n] = Number.isNaN(y) ? null : y;
      }
      const style = CURVE_STYLE[cv.kind], names = curveName(cv), name = names[0];
      const colour = cv.kind === "fold" ? "#000000" :
        D.curve_colours[cv.contact % D.curve_colours.length];
      withHalo({ type: "scatter", x: xs, y: ys, mode: "lines", connectgaps: false,
        line: { color: colour, width: style.width, dash: style.dash }, name: name,
        hovertemplate: names[1] + "<br>\u03b8 = (%{x:.2f}, %{y:.2f})\u00b0<extra></extra>" },
      cv.kind + "-" + cv.contact).forEach(function (t) { out.push(t); });
    });
    return out;
  }
  // which overlays a map can show
  function overlaysOf(key) {
    const m = MAPS[key];
    return { rolling: m.field === "mu_max" || m.field === "velocity_margin_deg",
      limits: key === "label", stability: key === "label" };
  }

  let zoomRev = 0;
  function renderMap() {
    const S = SHEETS[currentSheet], m = MAPS[currentMap], zz = zFor(currentSheet, currentMap);
    const hm = { type: "heatmap", x: T1, y: T2, z: zz.z, text: zz.text, name: m.short,
      hovertemplate: HOVER, hoverongaps: true };
    let title = "sheet " + currentSheet + ": " + m.title, top = 50;
    const traces = [];
    const quantity = m.field !== undefined;
    if (currentMap !== "label" && currentMap !== MODE_KEY) traces.push(noPoseTrace(currentSheet));
    traces.push(hm);
    const legend = [];
    if (currentMap === "label") {
      Object.assign(hm, { zmin: -0.5, zmax: 4.5, colorscale: D.label_colourscale,
        colorbar: { tickvals: [0, 1, 2, 3, 4],
          ticktext: ["no pose", "1 infeasible"].concat([2, 3, 4].map(labelName)),
          title: { text: "label" }, outlinewidth: 1, outlinecolor: "#888" } });
    } else if (currentMap === MODE_KEY) {
      const mode = modeLayer(currentSheet);
      Object.assign(hm, mode.heatmap);
      traces.push(mode.outline);
      title = mode.title;
      top = 110;
      if (!atMaps()) {
        title += "<br><span style='font-size:12px;color:#b00000'>not changed by the mu and " +
          "direction controls (the mode map is of mu = " + MM.friction_text + " only)</span>";
        top = 130;
      }
    } else if (currentMap === FORM_KEY) {
      const layer = formationLayer(currentSheet);
      Object.assign(hm, layer.heatmap);
      layer.extra.forEach(function (t) { traces.push(t); });
      title = layer.title;
      top = 95;
    } else {
      const r = zz.range;
      const bar = { title: { text: m.bar + (zz.log ? ", log scale" : "") } };
      if (zz.log) Object.assign(bar, logTicks(r.zmin, r.zmax));
      Object.assign(hm, { zmin: r.zmin, zmax: r.zmax, colorscale: D.colourscales[r.colourscale],
        colorbar: bar });
      if (m.depends) {
        const w = state.w;
        title += "<br><span style='font-size:12px'>" + (atMaps() ? "the maps' values: " :
          "recomputed on the page: ") + (m.depends === "mu_direction" ? "mu = " + fmt(state.mu) +
          ", " : "") + "joint velocity (" + fmt(w[0], 3) + ", " + fmt(w[1], 3) + ")" +
          (zz.log ? ", log colour scale" : "") + "</span>";
        top = 70;
      }
    }
    if (zz.inf !== null) {
      traces.push({ type: "heatmap", x: T1, y: T2, z: zz.inf, zmin: 0, zmax: 1,
        colorscale: [[0, D.unbounded_colour], [1, D.unbounded_colour]], showscale: false,
        name: "unbounded", hoverinfo: "skip" });
      legend.push(legendSquare("mu_max unbounded", D.unbounded_colour));
    }
    if (zz.npos !== null) {
      traces.push({ type: "heatmap", x: T1, y: T2, z: zz.npos, zmin: 0, zmax: 1,
        colorscale: [[0, D.not_positive_colour], [1, D.not_positive_colour]], showscale: false,
        name: "<= 0", hoverinfo: "skip" });
      legend.push(legendSquare("\u2264 0 (no log)", D.not_positive_colour));
    }
    if (quantity || currentMap === FORM_KEY) {
      legend.push(legendSquare("no pose", D.no_pose_colour));
      legend.push(legendSquare("pose, not valid", D.not_valid_colour));
    }
    const ov = overlaysOf(currentMap), overlay = [], shownKinds = [];
    function addOverlay(kind, traces) {
      if (traces.length) shownKinds.push(kind);
      traces.forEach(function (t) { overlay.push(t); });
    }
    if (ov.rolling && state.rolling) addOverlay("rolling", rollingTraces(currentSheet));
    if (ov.limits && state.limits) {
      addOverlay("limits", limitTraces(currentSheet,
        ["fold", "flush_next", "flush_prev", "link_start", "link_end"]));
    }
    if (ov.stability && state.stability) {
      addOverlay("stability", limitTraces(currentSheet, ["stability"]));
    }
    const whole = state.zoom === "window" || S.zoom.whole;
    const layout = {
      title: { text: title, font: { size: 15 } },
      margin: { l: 60, r: 20, t: top, b: 55 },
      xaxis: { title: { text: "\u03b8\u2081 = " + G.fingers[0].name + " angle (deg)" },
        range: whole ? [T1[0], T1[N1 - 1]] : S.zoom.x.slice() },
      yaxis: { title: { text: "\u03b8\u2082 = " + G.fingers[1].name + " angle (deg)" },
        range: whole ? [T2[0], T2[N2 - 1]] : S.zoom.y.slice() },
      plot_bgcolor: D.not_valid_colour, shapes: markerShapes(), hovermode: "closest",
      legend: { orientation: "h", x: 0, y: -0.12, font: { size: 11 },
        bgcolor: "rgba(225,225,225,0.9)" },
      uirevision: "map:" + currentSheet + ":" + state.zoom + ":" + zoomRev
    };
    Plotly.react(mapDiv, traces.concat(overlay, pathTraces(), legend), layout, CONFIG);
    mapDiv.dataset.sheet = currentSheet;
    mapDiv.dataset.map = currentMap;
    mapDiv.dataset.scale = zz.log ? "log" : "linear";
    mapDiv.dataset.overlays = shownKinds.join(",");
    document.querySelectorAll("button.sheet").forEach(function (b) {
      b.setAttribute("aria-pressed", b.dataset.sheet === currentSheet ? "true" : "false");
    });
    syncControls();
  }
  function show(st) {
    drawn = st;
    if (st.sheet !== currentSheet) {
      currentSheet = st.sheet;
      renderMap();
    } else {
      Plotly.relayout(mapDiv, { shapes: markerShapes() });
    }
    drawHand(st);
    readout(st, 1);
  }

  // ---- paths --------------------------------------------------------------------------
  const slider = document.getElementById("path-slider");
  const pathSelect = document.getElementById("path-select");
  const playButton = document.getElementById("play");
  const pathPos = document.getElementById("path-pos");
  function setWaypoint(k) {
    const P = D.paths[currentPath];
    k = Math.max(0, Math.min(P.n_waypoints - 1, k));
    slider.value = String(k);
    pathPos.textContent = "waypoint " + (k + 1) + " / " + P.n_waypoints + ", mu_max " +
      fmt(nullInf(P.mu_max[k]), 3) +
      (P.kind === "intercell" ? ", formation " + P.formation_labels[k].replace("|", " | ") : "");
    show(pathState(currentPath, k));
  }
  function stop() {
    if (playing !== null) { clearInterval(playing); playing = null; }
    playButton.innerHTML = "&#9654; Play";
  }
  function play() {
    const P = D.paths[currentPath];
    if (playing !== null) { stop(); return; }
    if (Number(slider.value) >= P.n_waypoints - 1) setWaypoint(0);
    const dt = Math.max(40, Math.min(250, 6000 / P.n_waypoints));
    playButton.innerHTML = "&#10074;&#10074; Pause";
    playing = setInterval(function () {
      const k = Number(slider.value) + 1;
      setWaypoint(k);
      if (k >= P.n_waypoints - 1) stop();
    }, dt);
  }
  function selectPath(pi) {
    stop();
    currentPath = pi;
    pathSelect.value = String(pi);
    slider.max = String(D.paths[pi].n_waypoints - 1);
    setWaypoint(0);
  }
  if (D.paths.length) {
    document.getElementById("path-controls").hidden = false;
    D.paths.forEach(function (P, pi) {
      const o = document.createElement("option");
      o.value = String(pi);
      o.textContent = P.label + " (sheet " + P.sheet + ")";
      pathSelect.appendChild(o);
    });
    pathSelect.addEventListener("change", function () { selectPath(Number(pathSelect.value)); });
    slider.addEventListener("input", function () { stop(); setWaypoint(Number(slider.value)); });
    playButton.addEventListener("click", play);
  }

  // ---- controls and events ------------------------------------------------------------
  const mapSelect = document.getElementById("map-select");
  D.maps.forEach(function (m) {
    const o = document.createElement("option");
    o.value = m.key; o.textContent = m.title;
    mapSelect.appendChild(o);
  });
  mapSelect.value = currentMap;
  mapSelect.addEventListener("change", function () { currentMap = mapSelect.value; renderMap(); });
  document.querySelectorAll("button.sheet").forEach(function (b) {
    b.addEventListener("click", function () {
      if (b.dataset.sheet === currentSheet) return;
      currentSheet = b.dataset.sheet;
      renderMap();
      if (drawn !== null && drawn.source === "cell") {
        show(cellState(currentSheet, drawn.i, drawn.j));
      }
    });
  });
  // the colour scale, mu, the direction of joint motion, the overlays and the zoom
  const muSlider = document.getElementById("mu-slider"), muInput = document.getElementById("mu-input");
  const dirSlider = document.getElementById("dir-slider"), dirInput = document.getElementById("dir-input");
  const dirText = document.getElementById("dir-text"), note = document.getElementById("state-note");
  const OVERLAYS = { rolling: "ov-rolling", limits: "ov-limits", stability: "ov-stability" };
  const MAPS_ANGLE = Math.atan2(MAPS_W[1], MAPS_W[0]) / DEG;
  function angleOf(w) { return Math.atan2(w[1], w[0]) / DEG; }
  muSlider.max = String(CTRL.mu_slider_max);
  function syncControls() {
    document.querySelectorAll("button.scale").forEach(function (b) {
      b.setAttribute("aria-pressed", b.dataset.scale === state.scale ? "true" : "false");
    });
    document.querySelectorAll("button.zoom").forEach(function (b) {
      b.setAttribute("aria-pressed", b.dataset.zoom === state.zoom ? "true" : "false");
    });
    const ov = overlaysOf(currentMap);
    Object.keys(OVERLAYS).forEach(function (k) {
      const box = document.getElementById(OVERLAYS[k]);
      box.checked = state[k];
      box.disabled = !ov[k];
      if (box.parentElement) box.parentElement.classList.toggle("off", !ov[k]);
    });
    muSlider.value = String(state.mu);
    if (document.activeElement !== muInput) muInput.value = String(state.mu);
    const a = angleOf(state.w);
    dirSlider.value = String(a);
    if (document.activeElement !== dirInput) dirInput.value = String(Math.round(a * 100) / 100);
    dirText.textContent = "w = (" + fmt(state.w[0], 3) + ", " + fmt(state.w[1], 3) + ")" +
      (state.w[0] === MAPS_W[0] && state.w[1] === MAPS_W[1] ? ", the maps'" : "");
    [muSlider, muInput, dirSlider, dirInput].forEach(function (e) { e.disabled = !CTRL.available; });
    note.innerHTML = stateNote();
  }
  // what the controls show, and what the page cannot show
  function stateNote() {
    const w = state.w, S = SHEETS[currentSheet], m = MAPS[currentMap];
    const mapsText = "mu = " + fmt(CTRL.mu) + ", joint velocity (" + fmt(MAPS_W[0], 3) + ", " +
      fmt(MAPS_W[1], 3) + ")";
    if (!CTRL.available) {
      return "The mu and direction controls need a scene with 3 contacts: every value is the " +
        "maps' (" + mapsText + ").";
    }
    let text;
    if (atMaps()) {
      text = "mu_max, the margin, the forces and the torques are the maps' (" + mapsText +
        "). Move mu or the direction to recompute them on the valid cells and " + CTRL.ring +
        " cells around them.";
    } else {
      text = "<b>Recomputed on the page</b> for the valid cells (and " + CTRL.ring +
        " cells around them): mu_max and the margin for joint velocity (" + fmt(w[0], 3) + ", " +
        fmt(w[1], 3) + "), the forces and torques of its all-sliding mode at mu = " +
        fmt(state.mu) + (CTRL.equal_friction ? "" : " (the maps' friction ratio " +
        CTRL.ratio.map(function (r) { return fmt(r, 3); }).join(" : ") + ")") +
        ". <b>Not on the page:</b> these values elsewhere (there hover and readout give the " +
        "maps', " + mapsText + ")" + (MM !== null ? "; the contact-mode layer (mu = " +
        MM.friction_text + " only: write a new page with --mu and --velocity)" : "") +
        (D.paths.length ? "; the paths (planned at the maps' mu, their own directions)" : "") + ".";
    }
    if (state.scale === "log" && m.field !== undefined) {
      const zz = S.z[currentMap];
      text += zz && !zz.log ? " Log scale: no positive values here, shown linear." :
        " Log colour scale: cells \u2264 0 in dark grey.";
    }
    return text;
  }
  function refreshState() {
    renderMap();
    if (drawn !== null && drawn.source === "cell") show(cellState(currentSheet, drawn.i, drawn.j));
  }
  let pending = null;
  function later() {  // one redraw per frame while a slider moves
    if (pending !== null) return;
    const go = function () { pending = null; refreshState(); };
    pending = typeof requestAnimationFrame === "function" ? requestAnimationFrame(go) :
      setTimeout(go, 0);
  }
  function setMu(mu, now) {
    if (!(mu >= 0) || !Number.isFinite(mu)) return;
    state.mu = Math.abs(mu - CTRL.mu) < 1e-12 ? CTRL.mu : mu;
    if (now) refreshState(); else later();
  }
  function setAngle(a, now) {
    if (!Number.isFinite(a)) return;
    state.w = Math.abs(a - MAPS_ANGLE) < 1e-9 ? MAPS_W.slice() :
      [Math.cos(a * DEG), Math.sin(a * DEG)];
    if (now) refreshState(); else later();
  }
  // for tests and the console: set any of mu, w (a joint velocity), angle (degrees),
  // scale, zoom and the overlays at once, then redraw
  function setState(upd) {
    if (upd.mu !== undefined) state.mu = upd.mu;
    if (upd.w !== undefined) {
      const n = Math.hypot(upd.w[0], upd.w[1]);
      state.w = [upd.w[0] / n, upd.w[1] / n];
    }
    if (upd.angle !== undefined) setAngle(upd.angle, false);
    if (upd.maps) { state.mu = CTRL.mu; state.w = MAPS_W.slice(); }
    ["scale", "zoom", "rolling", "limits", "stability"].forEach(function (k) {
      if (upd[k] !== undefined) state[k] = upd[k];
    });
    if (upd.zoom !== undefined) zoomRev++;
    refreshState();
  }
  muSlider.addEventListener("input", function () { setMu(Number(muSlider.value), false); });
  muInput.addEventListener("change", function () { setMu(Number(muInput.value), true); });
  dirSlider.addEventListener("input", function () { setAngle(Number(dirSlider.value), false); });
  dirInput.addEventListener("change", function () { setAngle(Number(dirInput.value), true); });
  document.getElementById("reset-state").addEventListener("click", function () {
    setState({ maps: true });
  });
  document.querySelectorAll("button.scale").forEach(function (b) {
    b.addEventListener("click", function () { setState({ scale: b.dataset.scale }); });
  });
  document.querySelectorAll("button.zoom").forEach(function (b) {
    b.addEventListener("click", function () { setState({ zoom: b.dataset.zoom }); });
  });
  Object.keys(OVERLAYS).forEach(function (k) {
    const box = document.getElementById(OVERLAYS[k]);
    box.addEventListener("change", function () {
      const upd = {};
      upd[k] = box.checked;
      setState(upd);
    });
  });

  // the cell under the cursor: a heatmap point's own cell, else (a curve's or a path's
  // point, which may lie a few pixels away) the cell at the mouse position
  function cursorCell(ev, pt) {
    const xa = mapDiv._fullLayout ? mapDiv._fullLayout.xaxis : null;
    const ya = mapDiv._fullLayout ? mapDiv._fullLayout.yaxis : null;
    if (!(pt.data && pt.data.type === "heatmap") && ev.event && xa && xa.p2l &&
      mapDiv.getBoundingClientRect) {
      const r = mapDiv.getBoundingClientRect();
      return [nearest(T1, xa.p2l(ev.event.clientX - r.left - xa._offset)),
        nearest(T2, ya.p2l(ev.event.clientY - r.top - ya._offset))];
    }
    return [nearest(T1, pt.x), nearest(T2, pt.y)];
  }
  function nearest(axis, x) {
    let best = 0;
    for (let k = 1; k < axis.length; k++) {
      if (Math.abs(axis[k] - x) < Math.abs(axis[best] - x)) best = k;
    }
    return best;
  }

  renderMap();
  mapDiv.on("plotly_click", function (ev) {
    if (!ev || !ev.points || !ev.points.length) return;
    const pt = ev.points[0];
    if (pt.data && pt.data.type !== "heatmap" && pt.data.meta !== undefined && pt.data.name) {
      if (currentPath !== pt.data.meta) selectPath(pt.data.meta);
      stop();
      setWaypoint(pt.pointNumber);
      return;
    }
    stop();
    const ij = cursorCell(ev, pt);
    show(cellState(currentSheet, ij[0], ij[1]));
  });
  mapDiv.on("plotly_hover", function (ev) {
    if (!ev || !ev.points || !ev.points.length) return;
    const ij = cursorCell(ev, ev.points[0]);
    readout(cellState(currentSheet, ij[0], ij[1]), 2);
  });

  if (D.paths.length) {  // the slider belongs to the first path until another is chosen
    slider.max = String(D.paths[0].n_waypoints - 1);
    pathPos.textContent = "waypoint \u2013 / " + D.paths[0].n_waypoints;
  }
  if (D.initial.path !== undefined) {
    selectPath(D.initial.path);
  } else {
    show(cellState(D.initial.sheet, D.initial.i, D.initial.j));
  }
  window.dexplanExplorer = {
    data: D, cellState: cellState, pathState: pathState, geometry: geometry,
    setState: setState, state: function () { return JSON.parse(JSON.stringify(state)); },
    dirValues: dirValues, zFor: zFor, colourRange: colourRange,
    formationsAt: FD !== null ? formationsAt : null,
    show: show, setWaypoint: setWaypoint, selectPath: selectPath,
    drawn: function () { return drawn; }
  };
  document.body.dataset.ready = "1";
}

(function () {
  "use strict";
  // The data's per-cell arrays are packed (zlib, bytes shuffled, base64: data.py's
  // pack()): they are inflated with the browser's DecompressionStream first, then the page
  // is built. window.dexplanReady resolves when it is drawn.
  const PACKED = "z64:";
  function b64bytes(s) {
    const bin = atob(s), out = new Uint8Array(bin.length);
    for (let k = 0; k < bin.length; k++) out[k] = bin.charCodeAt(k);
    return out;
  }
  async function inflate(s) {
    const colon = s.indexOf(":", PACKED.length);
    const size = Number(s.slice(PACKED.length, colon));
    const packed = b64bytes(s.slice(colon + 1));
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("deflate"));
    const raw = new Uint8Array(await new Response(stream).arrayBuffer());
    if (size === 1) return raw;
    const n = raw.length / size, out = new Uint8Array(raw.length);
    for (let b = 0; b < size; b++) {
      const off = b * n;
      for (let k = 0; k < n; k++) out[k * size + b] = raw[off + k];
    }
    return out;
  }
  // every packed string under the per-sheet parts is replaced by its bytes (Uint8Array)
  function inflateAll(doc) {
    const jobs = [];
    function walk(node) {
      if (node === null || typeof node !== "object") return;
      for (const key of Object.keys(node)) {
        const v = node[key];
        if (typeof v === "string" && v.startsWith(PACKED)) {
          jobs.push(inflate(v).then(function (b) { node[key] = b; }));
        } else if (v !== null && typeof v === "object") {
          walk(v);
        }
      }
    }
    walk(doc.sheets);
    if (doc.mode_map) walk(doc.mode_map.sheets);
    if (doc.formations) walk(doc.formations.sheets);
    return Promise.all(jobs);
  }
  function failed(err) {
    const info = document.getElementById("info");
    if (info) {
      info.textContent = "This browser could not read the page's data (" + err + "): the " +
        "page needs DecompressionStream (Chrome 80, Firefox 113, Safari 16.4 or newer).";
    }
    document.body.dataset.ready = "error";
    throw err;
  }
  // performance marks (dexplan-parsed, -inflated, -ready): how long the page takes
  function mark(name) {
    if (typeof performance !== "undefined" && performance.mark) performance.mark(name);
  }
  const RAW = JSON.parse(document.getElementById("dexplan-data").textContent);
  mark("dexplan-parsed");
  window.dexplanReady = inflateAll(RAW).then(function () {
    mark("dexplan-inflated");
    dexplanStart(RAW);
    mark("dexplan-ready");
  }).catch(failed);

})();
