/* keyposes skeleton player: original and rebuilt clip overlaid on a <canvas>.
 *
 * Each .kp-player element names a <script type="application/json"> block (data-json)
 * holding:
 *   joint_names [J], parents [J] (-1: no bone, all -1 for marker data), fps, start (file index of frame 0),
 *   frames [S]      0-based frame index of each embedded sample (all keys included),
 *   orig, rebuilt   [S * J * 3] joint positions in tenths of a centimetre (y up), or null,
 *   keys [K]        0-based key frame indices,
 *   pos_err [S]     mean joint position error per sample, cm,
 *   chan_err [S]    mean absolute channel error per sample,
 *   along [x, z]    the horizontal axis of the default camera,
 *   root [S * 2]    the root's ground position (x, z) per sample, tenths of a cm,
 *   contacts        {joints [F], spans [F][[first, last], ...], apexes [..], holds [[first, last], ..]},
 *                   0-based frames: drawn as lanes under the key marks, on the same frame axis.
 * Text from the data is only ever set through textContent, never parsed as HTML.
 */
(function () {
  "use strict";

  var COLORS = { orig: "#333333", rebuilt: "#ff7f0e", key: "#d62728", ground: "#c8ccd2", err: "#1f77b4" };

  function Player(el, data) {
    var self = this;
    this.el = el;
    this.d = data;
    this.J = data.joint_names.length;
    this.S = data.frames.length;
    this.idx = 0;
    this.playing = false;
    this.yaw = 0;
    this.keySet = {};
    this.sampleOfFrame = {};
    for (var i = 0; i < this.S; i++) this.sampleOfFrame[data.frames[i]] = i;
    for (var k = 0; k < data.keys.length; k++) this.keySet[data.keys[k]] = true;

    this.canvas = el.querySelector(".kp-canvas");
    this.ctx = this.canvas.getContext("2d");
    this.slider = el.querySelector(".kp-slider");
    this.playBtn = el.querySelector(".kp-play");
    this.frameOut = el.querySelector(".kp-frame");
    this.timeOut = el.querySelector(".kp-time");
    this.posErrOut = el.querySelector(".kp-poserr");
    this.chanErrOut = el.querySelector(".kp-chanerr");
    this.worstOut = el.querySelector(".kp-worst");
    this.keyOut = el.querySelector(".kp-keyflag");
    this.speedSel = el.querySelector(".kp-speed");
    this.showOrig = el.querySelector(".kp-show-orig");
    this.showRebuilt = el.querySelector(".kp-show-rebuilt");
    this.timeline = el.querySelector(".kp-timeline");
    this.errCanvas = el.querySelector(".kp-errcanvas");
    this.cursor = el.querySelector(".kp-cursor");
    this.contactsEl = el.querySelector(".kp-contacts");

    this.slider.min = "0";
    this.slider.max = String(this.S - 1);
    this.slider.value = "0";
    this.prepareView();
    this.buildTimeline();
    this.buildContacts();

    this.slider.addEventListener("input", function () { self.pause(); self.show(parseInt(self.slider.value, 10)); });
    this.playBtn.addEventListener("click", function () { if (self.playing) self.pause(); else self.play(); });
    if (this.showOrig) this.showOrig.addEventListener("change", function () { self.draw(); });
    if (this.showRebuilt) this.showRebuilt.addEventListener("change", function () { self.draw(); });
    el.addEventListener("keydown", function (ev) {
      if (ev.target && ev.target.tagName === "SELECT") return;
      if (ev.key === "ArrowRight" || ev.key === "ArrowLeft") {
        ev.preventDefault();
        self.pause();
        self.show(self.idx + (ev.key === "ArrowRight" ? 1 : -1));
      }
    });
    var dragging = null;
    this.canvas.addEventListener("pointerdown", function (ev) {
      dragging = { x: ev.clientX, yaw: self.yaw };
      self.canvas.setPointerCapture(ev.pointerId);
    });
    this.canvas.addEventListener("pointermove", function (ev) {
      if (!dragging) return;
      self.yaw = dragging.yaw + (ev.clientX - dragging.x) * 0.01;
      self.draw();
    });
    this.canvas.addEventListener("pointerup", function () { dragging = null; });
    this.canvas.addEventListener("dblclick", function () { self.yaw = 0; self.draw(); });
    window.addEventListener("resize", function () { self.drawTimeline(); });
    this.show(0);
  }

  Player.prototype.prepareView = function () {
    var d = this.d, J = this.J, S = this.S;
    var lo = Infinity, hi = -Infinity, ground = Infinity;
    var arr = d.orig || d.rebuilt;
    for (var s = 0; s < S; s++) {
      for (var j = 0; j < J; j++) {
        var y = arr[(s * J + j) * 3 + 1];
        if (y === null) continue;
        if (y < lo) lo = y;
        if (y > hi) hi = y;
      }
    }
    if (!isFinite(lo)) { lo = 0; hi = 1000; }
    ground = lo;
    this.ground = ground;
    this.height = Math.max(hi - lo, 1);
  };

  Player.prototype.buildTimeline = function () {
    var self = this, d = this.d;
    var n = d.frames[this.S - 1] + 1;
    this.nFrames = n;
    // Each mark's clickable area reaches halfway to its neighbours (capped), so marks never overlap.
    var cap = Math.max(0.5, 0.006 * (n - 1));
    for (var k = 0; k < d.keys.length; k++) {
      var f = d.keys[k];
      var lo = f - Math.min(cap, k > 0 ? (f - d.keys[k - 1]) / 2 : cap);
      var hi = f + Math.min(cap, k < d.keys.length - 1 ? (d.keys[k + 1] - f) / 2 : cap);
      var b = document.createElement("button");
      b.type = "button";
      b.className = "kp-key";
      b.dataset.frame = String(d.start + f);
      b.style.left = (n > 1 ? 100 * lo / (n - 1) : 0) + "%";
      b.style.width = (n > 1 ? 100 * (hi - lo) / (n - 1) : 1) + "%";
      var line = document.createElement("span");
      line.className = "kp-key-line";
      line.style.left = (100 * (f - lo) / (hi - lo)) + "%";
      b.appendChild(line);
      b.title = "key frame " + (d.start + f);
      b.setAttribute("aria-label", "jump to key frame " + (d.start + f));
      b.addEventListener("click", (function (frame) {
        return function () { self.pause(); self.show(self.sampleOfFrame[frame]); };
      })(f));
      this.timeline.appendChild(b);
    }
    this.timeline.addEventListener("click", function (ev) {
      if (ev.target !== self.timeline && ev.target !== self.errCanvas) return;
      var r = self.timeline.getBoundingClientRect();
      var f = Math.round((ev.clientX - r.left) / r.width * (n - 1));
      self.pause();
      self.show(self.nearestSample(f));
    });
    this.drawTimeline();
  };

  // One lane per foot joint (its contact spans), then the apexes and the holds, on the
  // timeline's frame axis: a span [a, b] covers frames a - 0.5 .. b + 0.5 of n - 1.
  Player.prototype.buildContacts = function () {
    var c = this.d.contacts, box = this.contactsEl, n = this.nFrames;
    if (!box || !c) return;
    function pct(f) { return n > 1 ? Math.max(0, Math.min(100, 100 * f / (n - 1))) : 0; }
    function lane(label, cls) {
      var row = document.createElement("div");
      row.className = "kp-lane " + cls;
      row.dataset.lane = label;
      var name = document.createElement("span");
      name.className = "kp-lane-name";
      name.textContent = label;
      row.appendChild(name);
      box.appendChild(row);
      return row;
    }
    function bar(row, a, b, cls, title) {
      var s = document.createElement("span");
      s.className = cls;
      s.dataset.first = String(a);
      s.dataset.last = String(b);
      s.style.left = pct(a - 0.5) + "%";
      s.style.width = Math.max(0, pct(b + 0.5) - pct(a - 0.5)) + "%";
      s.title = title;
      row.appendChild(s);
    }
    var start = this.d.start;
    for (var j = 0; j < c.joints.length; j++) {
      var row = lane(c.joints[j], "kp-lane-foot");
      for (var k = 0; k < c.spans[j].length; k++) {
        var sp = c.spans[j][k];
        bar(row, sp[0], sp[1], "kp-contact", c.joints[j] + " planted, frames " + (start + sp[0]) + "-" + (start + sp[1]));
      }
    }
    if (c.joints.length === 0) lane(c.note || "no feet", "kp-lane-none");
    var ap = lane("jump apexes", "kp-lane-apex");
    for (var a = 0; a < c.apexes.length; a++) bar(ap, c.apexes[a], c.apexes[a], "kp-apex", "jump apex, frame " + (start + c.apexes[a]));
    var ho = lane("holds", "kp-lane-hold");
    for (var h = 0; h < c.holds.length; h++) {
      bar(ho, c.holds[h][0], c.holds[h][1], "kp-hold", "hold, frames " + (start + c.holds[h][0]) + "-" + (start + c.holds[h][1]));
    }
  };

  Player.prototype.nearestSample = function (f) {
    var fr = this.d.frames, lo = 0, hi = this.S - 1;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (fr[mid] <= f) lo = mid; else hi = mid; }
    return (Math.abs(fr[hi] - f) < Math.abs(fr[lo] - f)) ? hi : lo;
  };

  Player.prototype.drawTimeline = function () {
    var c = this.errCanvas, d = this.d;
    var w = Math.max(1, this.timeline.clientWidth), h = Math.max(1, this.timeline.clientHeight);
    c.width = w; c.height = h;
    var ctx = c.getContext("2d");
    ctx.clearRect(0, 0, w, h);
    var err = d.pos_err, max = 0;
    for (var i = 0; i < err.length; i++) if (err[i] !== null && err[i] > max) max = err[i];
    if (max <= 0) return;
    var n = this.nFrames;
    ctx.beginPath();
    ctx.moveTo(0, h);
    for (var s = 0; s < this.S; s++) {
      var x = n > 1 ? d.frames[s] / (n - 1) * w : 0;
      var y = h - 2 - (err[s] === null ? 0 : err[s] / max) * (h - 6);
      ctx.lineTo(x, y);
    }
    ctx.lineTo(w, h);
    ctx.closePath();
    ctx.fillStyle = "rgba(31, 119, 180, 0.22)";
    ctx.fill();
    ctx.strokeStyle = COLORS.err;
    ctx.lineWidth = 1;
    ctx.stroke();
  };

  Player.prototype.play = function () {
    var self = this;
    if (this.idx >= this.S - 1) this.show(0);
    this.playing = true;
    this.playBtn.textContent = "Pause";
    var t0 = null, f0 = this.d.frames[this.idx];
    function step(ts) {
      if (!self.playing) return;
      if (t0 === null) t0 = ts;
      var speed = self.speedSel ? parseFloat(self.speedSel.value) : 1;
      var f = f0 + (ts - t0) / 1000 * self.d.fps * speed;
      var s = self.nearestSample(Math.floor(f));
      if (f >= self.d.frames[self.S - 1]) { self.show(self.S - 1); self.pause(); return; }
      if (s !== self.idx) self.show(s);
      self.raf = window.requestAnimationFrame(step);
    }
    this.raf = window.requestAnimationFrame(step);
  };

  Player.prototype.pause = function () {
    this.playing = false;
    if (this.raf) window.cancelAnimationFrame(this.raf);
    this.playBtn.textContent = "Play";
  };

  Player.prototype.show = function (s) {
    s = Math.max(0, Math.min(this.S - 1, s | 0));
    this.idx = s;
    var d = this.d, f = d.frames[s];
    this.slider.value = String(s);
    this.frameOut.textContent = String(d.start + f);
    this.el.dataset.frame = String(d.start + f);
    if (this.timeOut) this.timeOut.textContent = (f / d.fps).toFixed(2);
    var pe = d.pos_err[s], ce = d.chan_err ? d.chan_err[s] : null;
    this.posErrOut.textContent = pe === null || pe === undefined ? "n/a" : pe.toFixed(2);
    if (this.chanErrOut) this.chanErrOut.textContent = ce === null || ce === undefined ? "n/a" : ce.toFixed(3);
    if (this.keyOut) {
      var isKey = !!this.keySet[f];
      this.keyOut.textContent = isKey ? "key frame" : "between keys";
      this.keyOut.className = isKey ? "kp-keyflag kp-iskey" : "kp-keyflag";
    }
    if (this.worstOut) this.worstOut.textContent = this.worstJoint(s);
    if (this.cursor) this.cursor.style.left = (this.nFrames > 1 ? 100 * f / (this.nFrames - 1) : 0) + "%";
    this.draw();
  };

  Player.prototype.worstJoint = function (s) {
    var d = this.d, J = this.J;
    if (!d.orig || !d.rebuilt) return "n/a";
    var best = -1, bestJ = -1;
    for (var j = 0; j < J; j++) {
      var o = (s * J + j) * 3, e = 0;
      for (var c = 0; c < 3; c++) {
        var a = d.orig[o + c], b = d.rebuilt[o + c];
        if (a === null || b === null) { e = -1; break; }
        e += (a - b) * (a - b);
      }
      if (e > best) { best = e; bestJ = j; }
    }
    if (bestJ < 0) return "n/a";
    if (best < 0.25) return "none (under 0.1 cm)";
    return d.joint_names[bestJ] + " (" + (Math.sqrt(best) / 10).toFixed(1) + " cm)";
  };

  Player.prototype.project = function () {
    var a = this.d.along || [1, 0];
    var base = Math.atan2(a[1], a[0]);
    var ang = base + this.yaw;
    return [Math.cos(ang), Math.sin(ang)];
  };

  Player.prototype.draw = function () {
    var ctx = this.ctx, c = this.canvas, d = this.d, J = this.J, s = this.idx;
    var W = c.width, H = c.height;
    ctx.clearRect(0, 0, W, H);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, W, H);
    var ax = this.project();
    var o0 = s * J * 3;
    var cu = d.root[2 * s] * ax[0] + d.root[2 * s + 1] * ax[1];  // camera follows the root
    var scale = (H * 0.78) / this.height;
    var gy = H * 0.9;
    function X(x, z) { return W / 2 + ((x * ax[0] + z * ax[1]) - cu) * scale; }
    var self = this;
    function Y(y) { return gy - (y - self.ground) * scale; }

    ctx.strokeStyle = COLORS.ground;
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(0, gy); ctx.lineTo(W, gy);
    var tick = 500;  // 50 cm in tenths of a cm
    var first = Math.floor((cu - W / 2 / scale) / tick) * tick;
    for (var t = first; t < cu + W / 2 / scale + tick; t += tick) {
      var tx = W / 2 + (t - cu) * scale;
      ctx.moveTo(tx, gy); ctx.lineTo(tx, gy + 6);
    }
    ctx.stroke();

    var layers = [];
    if (d.rebuilt && (!this.showRebuilt || this.showRebuilt.checked)) layers.push([d.rebuilt, COLORS.rebuilt, 3.2, 0.9]);
    if (d.orig && (!this.showOrig || this.showOrig.checked)) layers.push([d.orig, COLORS.orig, 1.8, 1.0]);
    for (var L = 0; L < layers.length; L++) {
      var P = layers[L][0];
      ctx.strokeStyle = layers[L][1];
      ctx.lineWidth = layers[L][2];
      ctx.globalAlpha = layers[L][3];
      ctx.lineCap = "round";
      ctx.beginPath();
      for (var j = 0; j < J; j++) {
        var p = d.parents[j];
        if (p < 0) continue;
        var a = o0 + j * 3, b = o0 + p * 3;
        if (P[a] === null || P[b] === null) continue;
        ctx.moveTo(X(P[a], P[a + 2]), Y(P[a + 1]));
        ctx.lineTo(X(P[b], P[b + 2]), Y(P[b + 1]));
      }
      ctx.stroke();
      ctx.fillStyle = layers[L][1];
      for (var jj = 0; jj < J; jj++) {
        var q = o0 + jj * 3;
        if (P[q] === null) continue;
        ctx.beginPath();
        ctx.arc(X(P[q], P[q + 2]), Y(P[q + 1]), layers[L][2] * 0.8, 0, 2 * Math.PI);
        ctx.fill();
      }
    }
    ctx.globalAlpha = 1;
    ctx.font = "13px system-ui, sans-serif";
    ctx.fillStyle = "#1d1d1f";
    ctx.fillText("frame " + (d.start + d.frames[s]) + (this.keySet[d.frames[s]] ? "  (key)" : ""), 10, 20);
    ctx.fillStyle = COLORS.orig;
    ctx.fillText("original", W - 150, 20);
    ctx.fillStyle = COLORS.rebuilt;
    ctx.fillText("rebuilt from keys", W - 150, 38);
    ctx.fillStyle = "#5f6368";
    ctx.fillText("drag to turn, double-click to reset; ticks every 50 cm", 10, H - 8);
  };

  function init() {
    var players = document.querySelectorAll(".kp-player");
    for (var i = 0; i < players.length; i++) {
      var el = players[i];
      var src = document.getElementById(el.getAttribute("data-json"));
      if (!src) continue;
      el.kpPlayer = new Player(el, JSON.parse(src.textContent));
    }
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", init);
  else init();
})();
