/* The physics steps of one control period, in C: an optional fast path of run_episode.

   Why by hand: a single simulation re-poses its two tangent contact boxes before every physics
   step (butterfly_mj/mujoco/contact.py), and in Python that costs twice what mj_step itself
   does. No library does this update. The functions below repeat contact.py and rim.py operation
   for operation (same order, no fused multiply-add, the same libm functions Python's math module
   calls), so that the native and the Python paths give bit-identical episodes; a test checks it.
   Python calls them through ctypes with the model's and data's addresses and MuJoCo's own
   mj_step (no linking against libmujoco: the function pointer comes from the loaded library).
*/
#include <math.h>
#include <Python.h>
#include <mujoco/mujoco.h>

#define MAX_TERMS 64

typedef void (*mj_step_fn)(const mjModel *, mjData *);

typedef struct {
  /* the rim: delta(v) = c0 + sum a_i cos(k_i v) + b_i sin(k_i v), nonzero terms, k ascending */
  double c0;
  int nterms;
  int k[MAX_TERMS];
  double a[MAX_TERMS];
  double b[MAX_TERMS];
  /* the model */
  int hinge_qpos, hinge_dof; /* -1: plates locked */
  int ball_qpos, ball_dof;
  int box_body[2];
  int nbox;
  int npair;
  double depth;  /* box half-depth [m] */
  double radius; /* rolling radius [m] */
  /* adaptive impedance: on, g, d_high, d_low, safety */
  int adaptive;
  double g, d_high, d_low, safety;
  const int *geom_front; /* per geom: 1 on the front plate */
  int ball_geom;
} butterfly_setup;

typedef struct {
  double vartheta, tx, ty, posed_theta; /* the last pose */
  int without;                          /* physics steps without a contact, in a row */
} butterfly_state;

/* rim.RimSeries._sums with order 1 and rim.RimSeries.frame */
static void rim_frame(const butterfly_setup *s, double v, double out[6]) {
  double s1 = sin(v), c1 = cos(v);
  double d0 = s->c0 + 0.0 * v, d1 = 0.0 * v, d2 = 0.0 * v;
  double ck = c1, sk = s1;
  int k = 1;
  for (int i = 0; i < s->nterms; i++) {
    int kk = s->k[i];
    while (k < kk) {
      double c_next = ck * c1 - sk * s1, s_next = sk * c1 + ck * s1;
      ck = c_next;
      sk = s_next;
      k += 1;
    }
    double even = s->a[i] * ck + s->b[i] * sk, odd = s->b[i] * ck - s->a[i] * sk;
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

/* contact.tangent_pose (one iteration), runtime._pose_boxes and contact.impedance, into the
   body_pos (nbody x 3), body_quat (nbody x 4) and pair_solimp (npair x mjNIMP) of a model */
static void pose_into(const butterfly_setup *s, butterfly_state *w, const double st[6],
                      int impedance, double *body_pos, double *body_quat, double *pair_solimp) {
  double th = st[0], dth = st[1], cx = st[2], cy = st[3], vx = st[4], vy = st[5];
  double r[6];
  double v = w->vartheta;
  rim_frame(s, v, r);
  double rx = r[0], ry = r[1], r1x = r[2], r1y = r[3], r2x = r[4], r2y = r[5];
  double ex = rx - cx, ey = ry - cy;
  double dv = -(ex * r1x + ey * r1y) / (r1x * r1x + r1y * r1y + ex * r2x + ey * r2y);
  v = v + dv;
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
    double into = s->g * (sin(th) * nx + cos(th) * ny);
    double ratio = py_min(py_max(away, 0.0), INFINITY) / py_min(py_max(into, 1e-6), INFINITY);
    double dimp = py_min(py_max(1.0 - s->safety * ratio, s->d_low), s->d_high);
    for (int i = 0; i < s->npair; i++) pair_solimp[mjNIMP * i] = dimp;
  }
}

static void pose_boxes(const butterfly_setup *s, mjModel *m, butterfly_state *w,
                       const double st[6], int impedance) {
  pose_into(s, w, st, impedance, m->body_pos, m->body_quat, m->pair_solimp);
}

/* The rows of many simulations of one mujoco.batch.Batch: strides in doubles per simulation. */
typedef struct {
  const double *qpos, *qvel;
  long qpos_stride, qvel_stride;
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
    pose_into(s, &w, st, impedance, b->body_pos + i * b->body_pos_stride,
              b->body_quat + i * b->body_quat_stride,
              b->pair_solimp ? b->pair_solimp + i * b->pair_solimp_stride : NULL);
    b->vartheta[i] = w.vartheta;
    b->tx[i] = w.tx;
    b->ty[i] = w.ty;
    b->posed_theta[i] = w.posed_theta;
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
  pose_boxes(s, m, w, st, 1);
  const double *q = d->qpos + s->ball_qpos + 3, *om = d->qvel + s->ball_dof + 3;
  double qw = q[0], qx = q[1], qy = q[2], qz = q[3];
  double spin = 2 * (qx * qz - qw * qy) * om[0] + 2 * (qy * qz + qw * qx) * om[1] +
                (1 - 2 * (qx * qx + qy * qy)) * om[2];
  return fabs(st[4] * w->tx + st[5] * w->ty + s->radius * (spin - st[1]));
}

/* The physics steps of the period: mj_step (the forces it solved into force_out when given),
   then nsub - 1 more steps each after re-posing the boxes. Counts the steps without contact
   (not before settle_steps) in a row; returns the longest such run; *drops grows by the steps
   that ended without a contact. */
int butterfly_steps(const butterfly_setup *s, mjModel *m, mjData *d, butterfly_state *w,
                    mj_step_fn step, int nsub, int step0, int settle_steps, double *force_out,
                    int *drops) {
  double st[6];
  int longest = 0;
  for (int sub = 0; sub < nsub; sub++) {
    if (sub) {
      plate_state(s, d, st);
      pose_boxes(s, m, w, st, 0);
    }
    step(m, d);
    if (sub == 0 && force_out) forces(s, d, w, force_out);
    w->without = (step0 + sub < settle_steps) ? 0 : (w->without + 1) * (d->ncon == 0);
    *drops += w->without > 0;
    if (w->without > longest) longest = w->without;
  }
  return longest;
}

int butterfly_header_version(void) { return mjVERSION_HEADER; }

/* A CPython module of its own so that setuptools builds this file; Python loads it with ctypes. */
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native", NULL, -1, NULL};
PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
