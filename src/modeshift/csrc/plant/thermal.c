/* Lumped thermal model of the clutch plates and an energy-based wear estimate, one sample at a time
 * (documented in modeshift.plant.thermal): C dT/dt = P_f - G (T - T_h), integrated exactly for the friction
 * work's mean power held over the sample; wear dV = k_w (1 + beta max(0, T_bar - T_ref)) W_sl. */
#include <math.h>
#include "ms_plant_internal.h"

double ms_thermal_decay(double C_J_K, double G_W_K, double h_s) {
    /* exp(-G h / C): the share of the plates' excess temperature left after one sample */
    return exp(-G_W_K * h_s / C_J_K);
}

double ms_clutch_thermal_step(double T_C, double W_J, double h_s, double C_J_K, double G_W_K, double T_h_C,
                              double decay, double *heat_J) {
    /* the plate temperature after a sample with friction work W_J; *heat_J: the heat given to the housing */
    double T1;
    if (G_W_K == 0.0) {
        T1 = T_C + W_J / C_J_K;
    } else {
        double T_inf = T_h_C + (W_J / h_s) / G_W_K;
        T1 = T_inf + (T_C - T_inf) * decay;
    }
    *heat_J = W_J - C_J_K * (T1 - T_C);
    return T1;
}

double ms_wear_step(double W_J, double T0_C, double T1_C, double k_mm3_J, double T_ref_C, double beta_per_K) {
    /* facing volume worn over a sample, mm^3 */
    double T_bar = 0.5 * (T0_C + T1_C);
    return k_mm3_J * (1.0 + beta_per_K * ms_max(0.0, T_bar - T_ref_C)) * W_J;
}
