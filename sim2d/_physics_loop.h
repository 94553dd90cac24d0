/* The physics loop's state, shared by the C loop (_physics_loop.c) and the Python one; cffi
 * reads this file as its declarations (no preprocessor lines here). Units SI, frames as in
 * sim2d/_simulation.py: pymunk's, angles about -y (pitch = -angle). */

typedef struct { double x, y; } hp_vec; /* the layout of chipmunk's cpVect (cpFloat = double) */

typedef struct {
    /* constants, set once: the physics step (s), the firmware tick every `every` steps */
    double dt;
    long long every;
    long long log_every;  /* a log sample every this many steps; 0: none */
    /* leg: linkage and spring (leg_model.LegParams), motor, damping; see Simulation */
    double lmin, span, ma0, dma, ma_e, ma_e1, k1, k2, kf, inv_gear, c_leg, v_fric;
    double i3, m_stall, m_free, kp, kd, q_lo, q_hi, unsat_den, sat_den;
    double stall, inv_free;  /* tail motor: stall torque (N m), 1 / free speed (s/rad) */
    double m_c, m_f, m;      /* chassis + wheel, foot, total mass, kg */
    /* chipmunk: pymunk's space and bodies, and its functions, as addresses */
    void *space, *chassis, *foot, *wheel;
    void *space_step, *get_pos, *get_vel, *get_angle, *get_w, *set_force, *set_torque;
    /* state */
    long long nstep;       /* physics steps since the start */
    double q, qd;          /* leg motor angle (rad) and rate (rad/s) */
    double q_cmd, ut_cmd;  /* the firmware's motor angle command (rad), tail torque (N m) */
    int limp;              /* the leg motor is limp (e-stop, fallen) */
    int contacts;          /* foot-ground arbiters, counted by the collision callbacks */
    /* stance bookkeeping for the hop records: times s, force N, positions m, m/s */
    int in_contact;
    double t_contact, peak_force, contact_foot_x, stance_dur, stance_slip, last_peak_acc;
    double lo_vx, lo_vz, lo_z, apex;
    /* the bodies at the start of the current step, what a firmware tick samples: chassis
     * angle a (rad) and its sin/cos, leg length and rate along the leg (m, m/s), chassis
     * rate w_c and wheel rate relative to it w_rel (rad/s), the linkage's mechanical
     * advantage ma, crank angle th_c and tail angle relative to the chassis (rad); chassis
     * (c) and foot (f) positions p (m) and velocities v (m/s) */
    double a, s, co, leg, leg_rate, w_c, w_rel, ma, th_c, tail;
    double cpx, cpy, fpx, fpy, cvx, cvy, fvx, fvy;
    int pending;  /* the current step's state is read and its tick ran: finish it next */
    int stop;     /* why hp_run returned: 0 done, 1 a tick is due, 2 a log sample is due */
} hp_loop;

long long hp_run(hp_loop *loop, long long n);
