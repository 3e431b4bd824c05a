/* The lamp's outline seen from P (paper sec. 2-3): where P stands against a row's axis, the frame
 * of the tube's cross-section that faces P, and the silhouette generators of the true cylinder.
 * Shared by the diffuse term (eq. (1)-(2), diffuse.c) and the specular term (eq. (7)-(10),
 * specular.c), which integrate over the same outline. */
#ifndef CL_OUTLINE_H
#define CL_OUTLINE_H

#include "cylinderlight.h"

/* P against the axis of the row at across-offset `offset`. */
typedef struct {
    double base[3]; /* the axis point at x = 0: origin + offset * across */
    double x;       /* P's axis coordinate */
    double w[3];    /* from the axis to P, perpendicular to it */
    double dist;    /* |w|, P's distance from the axis line */
} cl_row_foot;

/* Fills foot; returns 0 when P is on the C-plane or behind it (the row gives P nothing). */
int cl_row_foot_of(const cl_rig *rig, double offset, const double P[3], cl_row_foot *foot);

/* The cross-section's frame: toward = w / dist (w and dist in any one unit, dist > 0), the unit
 * direction from the axis toward P, and width = axis x toward, across the line of sight. */
void cl_lamp_frame(const double axis[3], const double w[3], double dist, double toward[3],
                   double width[3]);

/* The silhouette of a tube of radius r seen from distance dist > r (both in one unit): a lateral
 * point is visible iff its outward normal faces P (the tube is convex), i.e. at angles phi about
 * toward with cos(phi) > r / dist; *c = cos(phi0) = r / dist and *s = sin(phi0), computed without
 * cancellation near the tube's surface. */
void cl_silhouette(double r, double dist, double *c, double *s);

/* The point r (c toward + s width) of the cross-section, relative to the axis: with (c, s) of
 * cl_silhouette and s of either sign, the silhouette generators (the outline's long edges). */
void cl_section_point(double r, double c, double s, const double toward[3], const double width[3],
                      double out[3]);

/* The light of each tube of a row seen whole from one point (a diffuse or a specular sum), kept
 * while the row's lines across the width are shaded: a line that sees tube k whole takes the
 * value its piece gave when the row was integrated unshadowed (the same piece with the same
 * arguments, so the same number) instead of integrating it again. */
#define CL_TUBE_MEMO 64 /* tubes a memo holds (a row of more: the others integrated each time) */
typedef struct {
    int32_t n;                  /* tubes it has a place for (the row's, at most CL_TUBE_MEMO) */
    uint8_t added[CL_TUBE_MEMO]; /* tube k's piece was integrated (not skipped) */
    double value[CL_TUBE_MEMO];
} cl_tube_memo;

/* Before a row is integrated: with iv NULL (the whole tubes) the memo is emptied for the row's
 * ntubes tubes, to be recorded; with parts (or no memo) nothing changes. */
void cl_tube_memo_clear(cl_tube_memo *memo, const double *iv, int32_t ntubes);

/* Is tube k of the row (x0, x1) seen whole by the parts iv[j..niv) (sorted, the first that may
 * overlap it), i.e. does one part cover [x0, x1]? Then its piece is the whole tube's. */
int cl_tube_seen_whole(const double *iv, int32_t niv, int32_t j, double x0, double x1);

#endif
