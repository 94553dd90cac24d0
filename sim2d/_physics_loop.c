/* The simulator's 2 kHz physics step in C: the series-elastic leg force, the leg motor, the
 * tail motor's torque-speed limit, chipmunk's step and the stance bookkeeping.
 *
 * It computes exactly what the Python loop in sim2d/_simulation.py (Simulation._step_python)
 * computes, operation for operation in the same order, so that a seed gives the same
 * trajectory bit for bit whichever loop runs (compiled with -ffp-contract=off: no fused
 * multiply-adds). tests/test_physics_loop.py holds the two to that. Change both together.
 *
 * Chipmunk is pymunk's own copy: its functions and the bodies come in as pointers from
 * pymunk's cffi module (sim2d/_physics_loop.py), so nothing here links against it. The
 * collision callbacks stay pymunk's Python ones; they count the foot's contacts in
 * loop->contacts.
 *
 * The firmware tick stays in Python: hp_run returns when one is due, with the bodies' state
 * of that step read into the struct, and the next call finishes the step.
 */
#include <math.h>

#include "_physics_loop.h"

typedef void (*hp_space_step)(void *space, double dt);
typedef hp_vec (*hp_get_vec)(const void *body);
typedef double (*hp_get_real)(const void *body);
typedef void (*hp_set_vec)(void *body, hp_vec v);
typedef void (*hp_set_real)(void *body, double v);


#define STOP_DONE 0
#define STOP_TICK 1
#define STOP_LOG 2

/* The bodies' state at the start of a step, and the crank angle (leg_model.crank_angle) */
static void read_state(hp_loop *L) {
    hp_get_vec get_pos = (hp_get_vec)L->get_pos, get_vel = (hp_get_vec)L->get_vel;
    hp_get_real get_angle = (hp_get_real)L->get_angle, get_w = (hp_get_real)L->get_w;
    double a = get_angle(L->chassis);
    double s = sin(a), co = cos(a);
    hp_vec cp = get_pos(L->chassis), fp = get_pos(L->foot);
    hp_vec cv = get_vel(L->chassis), fv = get_vel(L->foot);
    L->a = a;
    L->s = s;
    L->co = co;
    L->cpx = cp.x;
    L->cpy = cp.y;
    L->fpx = fp.x;
    L->fpy = fp.y;
    L->cvx = cv.x;
    L->cvy = cv.y;
    L->fvx = fv.x;
    L->fvy = fv.y;
    L->leg = (fp.x - cp.x) * s - (fp.y - cp.y) * co;
    L->leg_rate = (fv.x - cv.x) * s - (fv.y - cv.y) * co;
    L->w_c = get_w(L->chassis);
    L->w_rel = L->w_c - get_w(L->wheel); /* wheel rate relative to chassis about +y */
    double u = (L->leg - L->lmin) / L->span;
    u = u < 0.0 ? 0.0 : u > 1.0 ? 1.0 : u;
    L->ma = L->ma0 + L->dma * pow(u, L->ma_e);
    L->th_c = L->span * (L->ma0 * u + L->dma * pow(u, L->ma_e1) / L->ma_e1);
}

/* Forces from the state read_state took, chipmunk's step, the stance bookkeeping */
static void finish_step(hp_loop *L) {
    hp_get_vec get_pos = (hp_get_vec)L->get_pos, get_vel = (hp_get_vec)L->get_vel;
    hp_set_vec set_force = (hp_set_vec)L->set_force;
    hp_set_real set_torque = (hp_set_real)L->set_torque;
    double dt = L->dt, s = L->s, co = L->co, leg_rate = L->leg_rate;
    double q = L->q, qd = L->qd;
    /* series-elastic leg: quadratic torsional spring through the linkage's advantage */
    double twist = q * L->inv_gear - L->th_c;
    double tau_s = L->k1 * twist + L->k2 * twist * fabs(twist);
    double f_spring = L->ma * tau_s;
    /* dry friction ~ K_f |F| against the leg speed, viscous damping */
    double force = f_spring - L->kf * fabs(f_spring) * leg_rate / (fabs(leg_rate) + L->v_fric);
    force -= L->c_leg * leg_rate;
    hp_vec f = {force * s, -force * co};
    set_force(L->foot, f);
    /* leg motor: I3 q'' = u_m - tau_s / G, u_m = PD, torque-speed line; implicit */
    double load = tau_s * L->inv_gear, qd_new;
    double i3 = L->i3, m_stall = L->m_stall, m_free = L->m_free;
    if (L->limp) {
        qd_new = (i3 * qd - dt * load) / i3;
    } else {
        qd_new = (i3 * qd + dt * (L->kp * (L->q_cmd - q) - load)) / L->unsat_den;
        double u_m = L->kp * (L->q_cmd - q - qd_new * dt) - L->kd * qd_new;
        double u_hi = qd_new > 0.0 ? m_stall * (1.0 - qd_new / m_free) : m_stall;
        double u_lo = qd_new < 0.0 ? -m_stall * (1.0 + qd_new / m_free) : -m_stall;
        if (u_m > u_hi)
            qd_new = (i3 * qd + dt * (m_stall - load)) / L->sat_den;
        else if (u_m < u_lo)
            qd_new = (i3 * qd + dt * (-m_stall - load)) / L->sat_den;
    }
    q += qd_new * dt;
    if (q > L->q_hi) {
        q = L->q_hi;
        qd_new = 0.0;
    } else if (q < L->q_lo) {
        q = L->q_lo;
        qd_new = 0.0;
    }
    double m_react = -i3 * (qd_new - qd) / dt; /* rotor reaction on the chassis */
    L->q = q;
    L->qd = qd_new;
    /* tail motor: back-EMF limits it when the wheel's drive -ut and w_rel agree */
    double ut = L->ut_cmd, w_rel = L->w_rel;
    if (ut != 0.0) {
        double lim;
        if (-ut * w_rel > 0.0) {
            lim = L->stall * (1.0 - fabs(w_rel) * L->inv_free);
            if (lim < 0.0) lim = 0.0;
        } else {
            lim = L->stall;
        }
        if (ut > lim)
            ut = lim;
        else if (ut < -lim)
            ut = -lim;
    }
    hp_vec fc = {-f.x, -f.y};
    set_force(L->chassis, fc);
    set_torque(L->chassis, -(ut + m_react));
    set_torque(L->wheel, ut);
    ((hp_space_step)L->space_step)(L->space, dt);
    L->nstep += 1;
    double t = (double)L->nstep * dt;
    if (L->contacts > 0) {
        if (!L->in_contact) {
            L->in_contact = 1;
            L->t_contact = t;
            L->peak_force = force;
            L->contact_foot_x = get_pos(L->foot).x;
        } else if (force > L->peak_force) {
            L->peak_force = force;
        }
    } else if (L->in_contact) {
        L->in_contact = 0;
        L->stance_dur = t - L->t_contact;
        L->stance_slip = fabs(get_pos(L->foot).x - L->contact_foot_x);
        L->last_peak_acc = L->peak_force / L->m_c;
        hp_vec cp = get_pos(L->chassis), fp = get_pos(L->foot);
        hp_vec cv = get_vel(L->chassis), fv = get_vel(L->foot);
        L->lo_z = (L->m_c * cp.y + L->m_f * fp.y) / L->m;
        L->lo_vx = (L->m_c * cv.x + L->m_f * fv.x) / L->m;
        L->lo_vz = (L->m_c * cv.y + L->m_f * fv.y) / L->m;
        L->apex = -INFINITY;
    }
}

long long hp_run(hp_loop *L, long long n) {
    long long done = 0;
    L->stop = STOP_DONE;
    while (done < n) {
        if (!L->pending) {
            read_state(L);
            if (L->nstep % L->every == 0) {
                /* what only the tick reads: the tail angle relative to the chassis */
                L->tail = L->a - ((hp_get_real)L->get_angle)(L->wheel);
                L->pending = 1;
                L->stop = STOP_TICK;
                return done;
            }
        }
        L->pending = 0;
        finish_step(L);
        done += 1;
        if (L->log_every && L->nstep % L->log_every == 0) {
            L->stop = STOP_LOG;
            return done;
        }
    }
    return done;
}
