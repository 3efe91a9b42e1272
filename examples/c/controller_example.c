/* controller_example.c: one control tick with the generated self-collision model of Solo12.
 *
 * The model's C (solo12.c, solo12.h) comes from
 *     hybrid-collision codegen solo12 -o build/solo12        (or hc.generate_c(model, "build/solo12"))
 * For a model with another name, replace the prefix "solo12" / "SOLO12" below by its prefix
 * (the sanitised model name, see the generated header).
 *
 * Build and run:  make GEN_DIR=build/solo12 run
 * ANSI C (C89); nothing but the generated code and <stdio.h>. */
#include <stdio.h>

#include "solo12.h"

/* Your controller's own torque for this tick (here: a PD on a fixed reference). */
static void tracking_torque(const solo12_real q[SOLO12_NQ], const solo12_real v[SOLO12_NQ],
                            solo12_real tau[SOLO12_NQ])
{
  static const solo12_real q_ref[SOLO12_NQ] = {0, 0.8, -1.6, 0, 0.8, -1.6, 0, -0.8, 1.6, 0, -0.8, 1.6};
  const solo12_real kp = 5.0, kd = 0.1;
  int j;
  for (j = 0; j < SOLO12_NQ; ++j) tau[j] = kp * (q_ref[j] - q[j]) - kd * v[j];
}

int main(void)
{
  /* One measured state (rad, rad/s): the front legs swung inwards, their lower legs touching. */
  static const solo12_real q[SOLO12_NQ] = {-0.5, 0.6, -1.2, 0.5, 0.6, -1.2, 0.1, -0.7, 1.3, -0.1, -0.7, 1.3};
  static const solo12_real v[SOLO12_NQ] = {-0.2, 0.0, 0.1, 0.2, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  solo12_real d[SOLO12_NPAIRS], J[SOLO12_NPAIRS * SOLO12_NQ];
  solo12_real tau_safety[SOLO12_NQ], tau[SOLO12_NQ];
  solo12_real bad_q[SOLO12_NQ];
  double zero = 0.0;
  int k, j, status;

  /* Distances (m for capsule pairs, rad for joint-space pairs) and their Jacobian rows. */
  status = solo12_distances(q, d, J);
  if (status != SOLO12_OK) {
    fprintf(stderr, "solo12_distances rejected its input (code %d)\n", status);
    return 1;
  }
  for (k = 0; k < SOLO12_NPAIRS; ++k) {
    printf("pair %s d=%.9f dd/dq0=%.9f\n", solo12_pair_names[k], (double)d[k], (double)J[k * SOLO12_NQ]);
  }

  /* The control tick: your torque + the safety torque (eq. 9-10, already saturated). */
  tracking_torque(q, v, tau);
  status = solo12_safety_torque(q, v, tau_safety);
  if (status != SOLO12_OK) {
    /* non-finite q or v: the safety torque is all zero; here: stop with an error */
    fprintf(stderr, "solo12_safety_torque rejected its input (code %d)\n", status);
    return 1;
  }
  for (j = 0; j < SOLO12_NQ; ++j) {
    tau[j] += tau_safety[j];
    printf("tau %s safety=%.9f total=%.9f\n", solo12_joint_names[j], (double)tau_safety[j], (double)tau[j]);
  }

  /* A NaN from a broken sensor is reported, never propagated: code 1 (q), outputs zeroed. */
  for (j = 0; j < SOLO12_NQ; ++j) bad_q[j] = q[j];
  bad_q[3] = (solo12_real)(zero / zero);
  printf("nan q -> code %d, tau[0]=%g\n", solo12_safety_torque(bad_q, v, tau_safety), (double)tau_safety[0]);
  return 0;
}
