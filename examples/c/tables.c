/* Reads the ground-truth tables from the generated header (`multibounce tables --export
 * DIR --format header`): the directional albedo of GGX at a node and between nodes, and
 * the multiple-scattering albedo with a Schlick F0. Build: cc -I DIR examples/c/tables.c */
#include <stdio.h>

#include "multibounce_tables.h"

int main(void) {
    /* Roughness r = sqrt(alpha) and mu = cos(theta_i), as the table's axes. */
    const float node[2] = {1.0f, 1.0f};
    const float between[2] = {0.8f, 0.4f};
    const float ms[3] = {0.8f, 0.4f, 0.5f}; /* r, mu, F0 */
    printf("albedo_single_node %.9g\n", mb_table_lookup(&mb_albedo_ggx, node, MB_ALBEDO_GGX_SINGLE));
    printf("albedo_single_between %.9g\n", mb_table_lookup(&mb_albedo_ggx, between, MB_ALBEDO_GGX_SINGLE));
    printf("ms_schlick_between %.9g\n", mb_table_lookup(&mb_ms_schlick_ggx, ms, MB_MS_SCHLICK_GGX_E_MS));
    printf("stderr_node %.9g\n", mb_albedo_ggx.stderr[(mb_albedo_ggx.dims[1] * mb_albedo_ggx.dims[0] - 1) * 2]);
    return 0;
}
