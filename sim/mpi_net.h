/* mpi_net.h — the PE array split over MPI ranks (bin/mp2sim-mpi): the mp2_par calls of
 * mp2/sim.h over MPI, and the rank rule.  Private to sim/mpi_net.c and sim/mpi_main.c. */
#ifndef MP2_MPI_NET_H
#define MP2_MPI_NET_H

#include <mpi.h>
#include <stdint.h>

#include "mp2/sim.h"

/* The rank rule: K ranks split machine m when K divides its rows and, for K > 1, every
 * rank's share (pes / K PEs) is a power of two, so that the f32 sum tree splits at rank
 * boundaries.
 * 0 if K fits, else -1 with msg (one line, no newline) saying why and which counts fit. */
int mpi_rank_rule(const mp2_machine *m, int ranks, char *msg, size_t size);

typedef struct mpi_ctx mpi_ctx;

/* Attach to s (made by sim_init_range with this rank's share): s->par is set. */
mpi_ctx *mpi_attach(mp2_sim *s, MPI_Comm comm);
void mpi_detach(mpi_ctx *c);

/* Seconds and calls spent in MPI so far (this rank). */
double mpi_seconds(const mpi_ctx *c);
uint64_t mpi_calls(const mpi_ctx *c);
/* Add seconds spent in MPI calls made outside this file. */
void mpi_add_seconds(mpi_ctx *c, double sec);

#endif
