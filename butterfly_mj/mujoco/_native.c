/* The rim contact in C: MuJoCo's sphere-box narrow phase for the plates' rim edges, and the
   physics steps of one control period (an optional fast path of run_episode).

   Why by hand: no library computes the contact of a ball with the edge of a smooth figure-eight
   plate. MuJoCo collides meshes by their convex hulls (the concave waists fill) and polygons
   leave seams; its narrow phase is a replaceable table (mjCOLLISIONFUNC, API reference "Global
   variables"), so butterfly_rim_collide() below takes the ball-box pairs whose box the model
   marks as a rim edge and returns the exact contact with the smooth rim; every other pair goes to
   MuJoCo's own function. Everything MuJoCo steps (mj_step with nstep, rollout, the viewer) then
   rolls the ball.

   The step loop repeats contact.py and rim.py operation for operation (same order, no fused
   multiply-add, the same libm functions Python's math module calls), so that the native and the
   Python paths give bit-identical episodes; a test checks it. Python calls these functions
   through ctypes with the model's and data's addresses and MuJoCo's own mj_step (no linking
   against libmujoco: function pointers and the table's address come from the loaded library).
*/
#include <math.h>
#include <string.h>
#include <Python.h>
#include <mujoco/mujoco.h>

#define MAX_TERMS 64

/* The narrow phase's signature changed to mjPreContact in MuJoCo 4.2. */
#if mjVERSION_HEADER >= 4002000
#define BUTTERFLY_RIM_COLLISION 1
#else
#define BUTTERFLY_RIM_COLLISION 0
#endif

typedef void (*mj_step_fn)(const mjModel *, mjData *);

typedef struct {
  /* the rim: delta(v) = c0 + sum_k a[k-1] cos(k v) + b[k-1] sin(k v), k = 1..nterms */
  double c0;
  int nterms;
  double a[MAX_TERMS];
  double b[MAX_TERMS];
  /* the model */
  int hinge_qpos, hinge_dof; /* -1: plates locked */
  int ball_qpos, ball_dof;
  int box_body[2];
  int nbox;
  int iterations; /* Newton iterations of a pose (contact.tangent_pose) */
  int npair;
  double depth;  /* box half-depth [m] */
  double radius; /* rolling radius [m] */
  /* adaptive impedance: on, g, d_high, d_low, safety */
  int adaptive;
  double g, d_high, d_low, safety;
  int actuator;              /* the plate motor's index in ctrl, -1: plates locked */
  double plate_accel_gain;   /* theta'' per unit of ctrl under the motor alone [rad/s^2] */
  const int *geom_front; /* per geom: 1 on the front plate */
  int ball_geom;
} butterfly_setup;

typedef struct {
  double vartheta, tx, ty, posed_theta; /* the last pose */
  int without;                          /* physics steps without a contact, in a row */
} butterfly_state;

/* rim.RimSeries._sums with order 1 and rim.RimSeries.frame, for dense coefficients a, b of
   cos(k v), sin(k v), k = 1..n; the terms with a = b = 0 are skipped, as RimSeries._terms does.
   out: r, r', r'' (x, y each). */
static void rim_frame_of(double c0, int n, const double *a, const double *b, double v,
                         double out[6]) {
  double s1 = sin(v), c1 = cos(v);
  double d0 = c0 + 0.0 * v, d1 = 0.0 * v, d2 = 0.0 * v;
  double ck = c1, sk = s1;
  int k = 1;
  for (int i = 0; i < n; i++) {
    int kk = i + 1;
    if (a[i] == 0.0 && b[i] == 0.0) continue;
    while (k < kk) {
      double c_next = ck * c1 - sk * s1, s_next = sk * c1 + ck * s1;
      ck = c_next;
      sk = s_next;
      k += 1;
    }
    double even = a[i] * ck + b[i] * sk, odd = b[i] * ck - a[i] * sk;
    d0 = d0 + even;
    d1 = d1 + (double)kk * odd;
    d2 = d2 - (double)(kk * kk) * even;
  }
  double f = d2 - d0, g = 2.0 * d1;
  out[0] = d0 * s1;
  out[1] = d0 * c1;
  out[2] = d1 * s1 + d0 * c1;
  out[3] = d1 * c1 - d0 * s1;
  out[4] = f * s1 + g * c1;
  out[5] = f * c1 - g * s1;
}

static void rim_frame(const butterfly_setup *s, double v, double out[6]) {
  rim_frame_of(s->c0, s->nterms, s->a, s->b, v, out);
}

static double py_max(double x, double lo) { return lo > x ? lo : x; } /* Python's max(x, lo) */
static double py_min(double x, double hi) { return hi < x ? hi : x; } /* Python's min(x, hi) */

/* runtime.ButterflyMujoco._floats then contact.plate_frame, from one simulation's qpos, qvel */
static void plate_state_of(const butterfly_setup *s, const double *qpos, const double *qvel,
                           double st[6]) {
  double th = 0.0, dth = 0.0;
  if (s->hinge_qpos >= 0) {
    th = qpos[s->hinge_qpos];
    dth = qvel[s->hinge_dof];
  }
  double px = qpos[s->ball_qpos], py = qpos[s->ball_qpos + 1];
  double vx = qvel[s->ball_dof], vy = qvel[s->ball_dof + 1];
  double rvx = vx + dth * py, rvy = vy - dth * px;
  double c = cos(th), sn = sin(th);
  st[0] = th;
  st[1] = dth;
  st[2] = c * px + sn * py;
  st[3] = -sn * px + c * py;
  st[4] = c * rvx + sn * rvy;
  st[5] = -sn * rvx + c * rvy;
}

static void plate_state(const butterfly_setup *s, const mjData *d, double st[6]) {
  plate_state_of(s, d->qpos, d->qvel, st);
}

/* contact.tangent_pose (s->iterations), runtime._pose_boxes and contact.impedance, into the
   body_pos (nbody x 3), body_quat (nbody x 4) and pair_solimp (npair x mjNIMP) of a model */
static void pose_into(const butterfly_setup *s, butterfly_state *w, const double st[6],
                      int impedance, const double *ctrl, double *body_pos, double *body_quat,
                      double *pair_solimp) {
  double th = st[0], dth = st[1], cx = st[2], cy = st[3], vx = st[4], vy = st[5];
  double r[6];
  double v = w->vartheta, dv = 0.0;
  double rx = 0.0, ry = 0.0, r1x = 0.0, r1y = 0.0, r2x = 0.0, r2y = 0.0;
  for (int it = 0; it < s->iterations; it++) {
    rim_frame(s, v, r);
    rx = r[0], ry = r[1], r1x = r[2], r1y = r[3], r2x = r[4], r2y = r[5];
    double ex = rx - cx, ey = ry - cy;
    dv = -(ex * r1x + ey * r1y) / (r1x * r1x + r1y * r1y + ex * r2x + ey * r2y);
    v = v + dv;
  }
  rx = rx + dv * (r1x + 0.5 * dv * r2x);
  ry = ry + dv * (r1y + 0.5 * dv * r2y);
  r1x = r1x + dv * r2x;
  r1y = r1y + dv * r2y;
  double norm = sqrt(r1x * r1x + r1y * r1y);
  double tx = r1x / norm, ty = r1y / norm;
  double kappa = (r1y * r2x - r1x * r2y) / (norm * norm * norm);
  double half = 0.5 * atan2(ty, tx);
  double x = rx + s->depth * ty, y = ry - s->depth * tx, qw = cos(half), qz = sin(half);
  w->vartheta = v;
  w->tx = tx;
  w->ty = ty;
  w->posed_theta = th;
  for (int i = 0; i < s->nbox; i++) {
    int b = s->box_body[i];
    body_pos[3 * b] = x;
    body_pos[3 * b + 1] = y;
    body_quat[4 * b] = qw;
    body_quat[4 * b + 3] = qz;
  }
  if (impedance && s->adaptive) {
    double nx = -ty, ny = tx;
    double kappa_rho = kappa / (1.0 + s->radius * kappa);
    double s_dot = vx * tx + vy * ty;
    double away = nx * (dth * dth * cx + 2.0 * dth * vy) + ny * (dth * dth * cy - 2.0 * dth * vx) +
                  kappa_rho * s_dot * s_dot;
    double ddth = s->actuator >= 0 ? ctrl[s->actuator] * s->plate_accel_gain : 0.0;
    double into = s->g * (sin(th) * nx + cos(th) * ny) + ddth * (ny * cx - nx * cy);
    double ratio = py_min(py_max(away, 0.0), INFINITY) / py_min(py_max(into, 1e-6), INFINITY);
    double dimp = py_min(py_max(1.0 - s->safety * ratio, s->d_low), s->d_high);
    for (int i = 0; i < s->npair; i++) pair_solimp[mjNIMP * i] = dimp;
  }
}

static void pose_boxes(const butterfly_setup *s, mjModel *m, const mjData *d,
                       butterfly_state *w, const double st[6], int impedance) {
  pose_into(s, w, st, impedance, d->ctrl, m->body_pos, m->body_quat, m->pair_solimp);
}

/* The rows of many simulations of one mujoco.batch.Batch: strides in doubles per simulation. */
typedef struct {
  const double *qpos, *qvel, *ctrl;
  long qpos_stride, qvel_stride, ctrl_stride;
  double *body_pos, *body_quat, *pair_solimp;
  long body_pos_stride, body_quat_stride, pair_solimp_stride;
  double *vartheta, *tx, *ty, *posed_theta; /* per simulation: the last pose */
} butterfly_batch;

/* BatchRunner.update_contact_geometry for the simulations ids[0..n): pose each one's boxes
   (and with impedance its contact impedance) for its current state, as a single simulation. */
void butterfly_pose_batch(const butterfly_setup *s, const butterfly_batch *b, const long *ids,
                          int n, int impedance) {
  double st[6];
  butterfly_state w;
  for (int j = 0; j < n; j++) {
    long i = ids[j];
    plate_state_of(s, b->qpos + i * b->qpos_stride, b->qvel + i * b->qvel_stride, st);
    w.vartheta = b->vartheta[i];
    pose_into(s, &w, st, impedance, b->ctrl + i * b->ctrl_stride,
              b->body_pos ? b->body_pos + i * b->body_pos_stride : NULL,
              b->body_quat ? b->body_quat + i * b->body_quat_stride : NULL,
              b->pair_solimp ? b->pair_solimp + i * b->pair_solimp_stride : NULL);
    b->vartheta[i] = w.vartheta;
    b->tx[i] = w.tx;
    b->ty[i] = w.ty;
    b->posed_theta[i] = w.posed_theta;
  }
}

/* BatchRunner.get_states for ids[0..n): (theta, phi, theta', phi') into out (n x 4), phi
   unwrapped against each simulation's last reading (contact.ball_angle; turns and last_phi are
   updated). nearbyint rounds half to even, as Python's round and numpy's do. */
void butterfly_read_batch(const butterfly_setup *s, const butterfly_batch *b, const long *ids,
                          int n, double *turns, double *last_phi, double *out) {
  const double two_pi = 2.0 * M_PI;
  double st[6];
  for (int j = 0; j < n; j++) {
    long i = ids[j];
    plate_state_of(s, b->qpos + i * b->qpos_stride, b->qvel + i * b->qvel_stride, st);
    double cx = st[2], cy = st[3], vx = st[4], vy = st[5];
    double raw = atan2(cx, cy);
    double t = turns[i] - two_pi * nearbyint((raw + turns[i] - last_phi[i]) / two_pi);
    double phi = raw + t;
    turns[i] = t;
    last_phi[i] = phi;
    out[4 * j] = st[0];
    out[4 * j + 1] = phi;
    out[4 * j + 2] = st[1];
    out[4 * j + 3] = (vx * cy - vy * cx) / (cx * cx + cy * cy);
  }
}

/* BatchRunner.slip_speeds for ids[0..n) along the tangents of the last pose (contact.ball_spin
   and contact.slip_speed) into out (n). */
void butterfly_slip_batch(const butterfly_setup *s, const butterfly_batch *b, const long *ids,
                          int n, double *out) {
  double st[6];
  for (int j = 0; j < n; j++) {
    long i = ids[j];
    const double *qpos = b->qpos + i * b->qpos_stride, *qvel = b->qvel + i * b->qvel_stride;
    plate_state_of(s, qpos, qvel, st);
    const double *q = qpos + s->ball_qpos + 3, *w = qvel + s->ball_dof + 3;
    double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
    double spin = 2 * (qx * qz - qw * qy) * w[0] + 2 * (qy * qz + qw * qx) * w[1] +
                  (1 - 2 * (qx * qx + qy * qy)) * w[2];
    out[j] = fabs(st[4] * b->tx[i] + st[5] * b->ty[i] + s->radius * (spin - st[1]));
  }
}

/* runtime.contact_forces_per_plate: out = (Fn front, Fn back, Fs front, Fs back, count) */
static void forces(const butterfly_setup *s, const mjData *d, const butterfly_state *w,
                   double out[5]) {
  double fn[2] = {0.0, 0.0}, fs[2] = {0.0, 0.0};
  int count = 0;
  if (d->ncon == 0) {
    for (int i = 0; i < 5; i++) out[i] = 0.0;
    return;
  }
  double c = cos(w->posed_theta), sn = sin(w->posed_theta);
  double wtx = c * w->tx - sn * w->ty, wty = sn * w->tx + c * w->ty;
  for (int i = 0; i < d->ncon; i++) {
    const mjContact *con = d->contact + i;
    int other;
    double sign;
    if (con->geom[0] == s->ball_geom) {
      other = con->geom[1];
      sign = -1.0;
    } else if (con->geom[1] == s->ball_geom) {
      other = con->geom[0];
      sign = 1.0;
    } else {
      continue;
    }
    count += 1;
    int adr = con->efc_address;
    if (adr < 0) continue;
    const double *fr = con->frame;
    double f0 = d->efc_force[adr], f1 = d->efc_force[adr + 1], f2 = d->efc_force[adr + 2];
    double fx = sign * (fr[0] * f0 + fr[3] * f1 + fr[6] * f2);
    double fy = sign * (fr[1] * f0 + fr[4] * f1 + fr[7] * f2);
    int side = s->geom_front[other] ? 0 : 1;
    fs[side] += fx * wtx + fy * wty;
    fn[side] += -fx * wty + fy * wtx;
  }
  out[0] = fn[0];
  out[1] = fn[1];
  out[2] = fs[0];
  out[3] = fs[1];
  out[4] = (double)count;
}

/* The start of a control period: pose the boxes with the impedance; returns the slip speed
   (contact.ball_spin and contact.slip_speed at the state the boxes were posed for). */
double butterfly_begin(const butterfly_setup *s, mjModel *m, const mjData *d,
                       butterfly_state *w) {
  double st[6];
  plate_state(s, d, st);
  pose_boxes(s, m, d, w, st, 1);
  const double *q = d->qpos + s->ball_qpos + 3, *om = d->qvel + s->ball_dof + 3;
  double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
  double spin = 2 * (qx * qz - qw * qy) * om[0] + 2 * (qy * qz + qw * qx) * om[1] +
                (1 - 2 * (qx * qx + qy * qy)) * om[2];
  return fabs(st[4] * w->tx + st[5] * w->ty + s->radius * (spin - st[1]));
}

/* The physics steps of the period: mj_step (the forces it solved into force_out when given),
   then nsub - 1 more steps, each after re-posing the boxes (tangent boxes only). Counts the steps without contact
   (not before settle_steps) in a row; returns the longest such run; *drops grows by the steps
   that ended without a contact. */
int butterfly_steps(const butterfly_setup *s, mjModel *m, mjData *d, butterfly_state *w,
                    mj_step_fn step, int nsub, int step0, int settle_steps, double *force_out,
                    int *drops) {
  double st[6];
  int longest = 0;
  for (int sub = 0; sub < nsub; sub++) {
    if (sub && s->nbox) { /* tangent boxes; the engine's rim contact needs no posing */
      plate_state(s, d, st);
      pose_boxes(s, m, d, w, st, 0);
    }
    step(m, d);
    if (sub == 0 && force_out) forces(s, d, w, force_out);
    w->without = (step0 + sub < settle_steps) ? 0 : (w->without + 1) * (d->ncon == 0);
    *drops += w->without > 0;
    if (w->without > longest) longest = w->without;
  }
  return longest;
}

/* ------------------------------------------------------------------ the rim narrow phase

   A model opts in with a numeric "butterfly_rim" (c0, n, a_1..a_n, b_1..b_n: the rim's series
   delta(v) = c0 + sum a_k cos kv + b_k sin kv in the plate frame) and by giving each rim-edge box
   geom the user value RIM_EDGE_MARK first (<size nuser_geom="1"/>, user="1"). The box stands for
   one plate: its frame is the plate frame (x, y in the plate's plane, z along the hinge), its
   faces at z = +-half height are the plate's faces, and it must enclose the whole rim (it is the
   pair's bounding volume). The ball is the sphere; its radius is the geom's size. */

#define RIM_EDGE_MARK 1.0
#define RIM_NEWTON_MAX 12

#if BUTTERFLY_RIM_COLLISION
static mjfCollision original_sphere_box = NULL;

/* The "butterfly_rim" numeric's address in numeric_data, or -1 when the model has none. */
static int rim_numeric(const mjModel *m) {
  for (int i = 0; i < m->nnumeric; i++) {
    if (strcmp(m->names + m->name_numericadr[i], "butterfly_rim") == 0) return i;
  }
  return -1;
}

static int is_rim_edge(const mjModel *m, int g) {
  return m->nuser_geom >= 1 && m->geom_user[(long)g * m->nuser_geom] == RIM_EDGE_MARK;
}

/* The rim point closest to the point (cx, cy) of the plate frame: Newton on
   (r(v) - c) . r'(v) = 0 from the polar angle of c (the rim is star-shaped about the hinge),
   until the step is below 1e-15 rad (4-6 iterations here); returns v. */
static double closest_rim_angle(double c0, int n, const double *a, const double *b, double cx,
                                double cy) {
  double v = atan2(cx, cy), r[6];
  for (int it = 0; it < RIM_NEWTON_MAX; it++) {
    rim_frame_of(c0, n, a, b, v, r);
    double ex = r[0] - cx, ey = r[1] - cy;
    double slope = r[2] * r[2] + r[3] * r[3];
    double curve = slope + ex * r[4] + ey * r[5];
    /* far inside a concave stretch the Hessian can vanish: fall back to a gradient step */
    double dv = -(ex * r[2] + ey * r[3]) / (curve > 0.1 * slope ? curve : slope);
    v += dv;
    if (fabs(dv) < 1e-15) break;
  }
  return v;
}

/* The contact of the ball (sphere g1) with the rim edge of plate box g2: the nearest point of
   the plate's edge corner line (the rim at the box face toward the ball) to the ball centre.
   normal: from the ball to the corner (geom1 to geom2, MuJoCo's convention); tangent: along the
   rim; dist = |centre - corner| - R_b (negative: penetration), signed by the side of the rim the
   centre is on; pos: the midpoint between the ball's surface and the corner. */
static int rim_contact(const mjModel *m, const mjData *d, mjPreContact *con, int g1, int g2,
                       mjtNum margin, int numeric) {
  const double *data = m->numeric_data + m->numeric_adr[numeric];
  int size = m->numeric_size[numeric];
  int n = size >= 2 ? (int)data[1] : -1;
  if (n < 0 || n > MAX_TERMS || size != 2 + 2 * n) return 0; /* malformed: no contact */
  const double c0 = data[0], *a = data + 2, *b = data + 2 + n;
  const double *bp = d->geom_xpos + 3 * g2, *bm = d->geom_xmat + 9 * g2;
  const double *sp = d->geom_xpos + 3 * g1;
  double radius = m->geom_size[3 * g1], half_height = m->geom_size[3 * g2 + 2];
  /* the ball centre in the box (plate) frame: xmat' (p - xpos) */
  double w[3] = {sp[0] - bp[0], sp[1] - bp[1], sp[2] - bp[2]};
  double cx = bm[0] * w[0] + bm[3] * w[1] + bm[6] * w[2];
  double cy = bm[1] * w[0] + bm[4] * w[1] + bm[7] * w[2];
  double cz = bm[2] * w[0] + bm[5] * w[1] + bm[8] * w[2];
  double v = closest_rim_angle(c0, n, a, b, cx, cy), r[6];
  rim_frame_of(c0, n, a, b, v, r);
  double norm = sqrt(r[2] * r[2] + r[3] * r[3]);
  double tx = r[2] / norm, ty = r[3] / norm;
  double zc = cz > 0.0 ? half_height : -half_height; /* the face toward the ball */
  double h = (cx - r[0]) * (-ty) + (cy - r[1]) * tx;  /* along n_out = (-ty, tx) */
  double dz = zc - cz;
  double length = sqrt(h * h + dz * dz);
  double dist = (h > 0.0 ? length : -length) - radius;
  if (dist > margin || length == 0.0) return 0;
  /* ball -> corner: -h n_out in the plane; past the rim (h < 0) the plate still pushes out */
  double ah = fabs(h);
  double nl[3] = {ah * ty / length, -ah * tx / length, dz / length};
  double tl[3] = {tx, ty, 0.0};
  double reach = radius + 0.5 * dist;
  con->dist = dist;
  for (int i = 0; i < 3; i++) {
    double nw = bm[3 * i] * nl[0] + bm[3 * i + 1] * nl[1] + bm[3 * i + 2] * nl[2];
    con->normal[i] = nw;
    con->tangent[i] = bm[3 * i] * tl[0] + bm[3 * i + 1] * tl[1] + bm[3 * i + 2] * tl[2];
    con->pos[i] = sp[i] + reach * nw;
  }
  return 1;
}

/* The table entry [mjGEOM_SPHERE][mjGEOM_BOX]: the rim contact for marked boxes of a model with
   the rim numeric, MuJoCo's own sphere-box function for every other pair. Stateless and
   read-only on the model, so it is safe in rollout's threads. */
static int butterfly_rim_collide(const mjModel *m, mjData *d, mjPreContact *con, int g1, int g2,
                                 mjtNum margin) {
  if (m->geom_type[g1] == mjGEOM_SPHERE && m->geom_type[g2] == mjGEOM_BOX && is_rim_edge(m, g2)) {
    int numeric = rim_numeric(m);
    if (numeric >= 0) return rim_contact(m, d, con, g1, g2, margin, numeric);
  }
  return original_sphere_box(m, d, con, g1, g2, margin);
}

/* Install into MuJoCo's table (its address from the loaded library): 1 installed now, 0 already
   installed. The first original entry is kept for the pairs this function does not own. */
int butterfly_install_rim_collision(mjfCollision *table) {
  mjfCollision *entry = table + mjGEOM_SPHERE * mjNGEOMTYPES + mjGEOM_BOX;
  if (*entry == butterfly_rim_collide) return 0;
  original_sphere_box = *entry;
  *entry = butterfly_rim_collide;
  return 1;
}

/* Put MuJoCo's own function back (tests compare a plain model with and without). */
int butterfly_uninstall_rim_collision(mjfCollision *table) {
  mjfCollision *entry = table + mjGEOM_SPHERE * mjNGEOMTYPES + mjGEOM_BOX;
  if (*entry != butterfly_rim_collide) return 0;
  *entry = original_sphere_box;
  return 1;
}

int butterfly_rim_collision_built(void) { return 1; }
int butterfly_geom_types(void) { return mjNGEOMTYPES; }
#else
int butterfly_rim_collision_built(void) { return 0; }
int butterfly_geom_types(void) { return mjNGEOMTYPES; }
#endif

int butterfly_header_version(void) { return mjVERSION_HEADER; }

/* A CPython module of its own so that setuptools builds this file; Python loads it with ctypes. */
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, NULL};
PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
