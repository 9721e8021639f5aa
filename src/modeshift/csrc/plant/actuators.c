/* Actuators between the controller's commands and the driveline (one scenario, one sample).
 *
 * Each feature is optional and off in paper-2014 (ideal actuators): torque limits (motor
 * |T_m| <= min(T_m,max, P_max / |w_m|); engine + ISG T_e,min <= T_e <= T_peak s(n_e) + T_isg,max; clutch
 * 0 <= F_c <= F_c,max), evaluated at the true shaft speeds at the start of the sample; the idle governor
 * K max(0, w_idle - w_e); the engine's transport delay of whole samples (a FIFO); first-order lags
 * integrated exactly for the held input, the driveline driven by their exact mean over the sample; the
 * clutch force rate limit; the ISG start at its torque limit.  The documentation of each model is in
 * modeshift.plant.actuators.
 */
#include <math.h>
#include "ms_physics.h"
#include "ms_plant_internal.h"

void ms_actuators_apply(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_c, double T_e,
                        int engine_on, double h, double *Tm_mean, double *cap_mean, double *Te_mean) {
    double wm = s->omega_m_rad_s;
    double we = s->omega_e_rad_s;
    double w_idle = p->omega_idle_rad_s;
    int limits = p->limits != 0;
    /* motor: limit, lag */
    double u_m = T_m;
    if (limits) {
        double lim = ms_motor_torque_limit_Nm(p->T_m_max_Nm, p->P_m_max_W, wm);
        u_m = ms_clip(u_m, -lim, lim);
    }
    *Tm_mean = ms_lag_zoh(s->y_m_Nm, u_m, p->tau_m_s, h, &s->y_m_Nm);
    /* clutch: force request, rate limit, lag */
    double F_cmd = ms_min(fabs(T_c) / p->K_F_m, p->F_max_N);
    double step = p->rate_F_N_s > 0.0 ? p->rate_F_N_s * h : INFINITY;
    s->F_in_N = s->F_in_N + ms_clip(F_cmd - s->F_in_N, -step, step);
    double F_mean = ms_lag_zoh(s->F_c_N, s->F_in_N, p->tau_c_s, h, &s->F_c_N);
    *cap_mean = p->K_F_m * ms_max(F_mean, 0.0);
    /* engine: start, governor, limits, delay, lag */
    int running = s->running != 0;
    int starting = engine_on && !running;
    int cranking;
    if (p->isg_start != 0) {
        cranking = starting && we < w_idle;
        running = (running || (starting && !cranking)) && engine_on;
    } else {
        cranking = 0;
        running = engine_on;
    }
    s->running = running ? 1 : 0;
    s->cranking = cranking ? 1 : 0;
    double u_e = T_e + p->K_gov_Nms_rad * ms_max(w_idle - we, 0.0);
    if (limits) {
        double hi = ms_engine_full_load_Nm(p->T_e_peak_Nm, we) + p->T_isg_max_Nm;
        u_e = ms_clip(u_e, p->T_e_min_Nm, hi);
    }
    if (!running) u_e = 0.0;
    int d = p->delay_samples;
    if (d > MS_MAX_DELAY) d = MS_MAX_DELAY; /* the scenario allows at most MS_MAX_DELAY; never past the line */
    if (d > 0) {
        double first = s->delay_line_Nm[0];
        for (int q = 0; q < d - 1; q++) s->delay_line_Nm[q] = s->delay_line_Nm[q + 1];
        s->delay_line_Nm[d - 1] = u_e;
        u_e = running ? first : 0.0;
    }
    double y_e;
    double Te_m = ms_lag_zoh(s->y_e_Nm, u_e, p->tau_e_s, h, &y_e);
    s->y_e_Nm = running ? y_e : 0.0;
    if (!running) Te_m = 0.0;
    if (cranking) Te_m = p->T_isg_max_Nm; /* the ISG cranks at its limit */
    *Te_mean = Te_m;
}

void ms_actuators_after_step(const ms_plant_params *p, ms_plant_state *s) {
    /* end of a sample with the actuator model: the ISG start ends at idle */
    if (s->cranking != 0 && s->omega_e_rad_s >= p->omega_idle_rad_s) {
        s->running = 1;
        s->cranking = 0;
    }
}
