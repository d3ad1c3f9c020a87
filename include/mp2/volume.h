/* volume.h — scalar volumes for the renderer: raw 8/16-bit files, VolPack .den, NIfTI-1
 * (.nii, .nii.gz), built-in phantoms and the names `make data` fetches.  Every volume ends up
 * as an N³ cube of 8-bit voxels, N a power of two from 16 to 512, the data centred and padded
 * with zeros (DESIGN.md §6).  Fallible functions return 0 / -1 after one error line. */
#ifndef MP2_VOLUME_H
#define MP2_VOLUME_H

#include <stddef.h>
#include <stdint.h>

enum { VOL_MIN_N = 16, VOL_MAX_N = 512 };

typedef struct vol {
    uint32_t n;          /* cube edge N (power of two, VOL_MIN_N..VOL_MAX_N) */
    uint8_t *v;          /* N³ voxels, v[(z*N + y)*N + x], x fastest */
    uint32_t src_dim[3]; /* dimensions (x, y, z) of the data as read, before padding */
    uint32_t src_n;      /* cube edge after padding, before resampling to the requested size */
    char spec[256];      /* the volume specification it was loaded from (for reports) */
} vol_t;

/* Voxel index in an N³ cube. */
static inline size_t vol_index(uint32_t n, uint32_t x, uint32_t y, uint32_t z)
{
    return ((size_t)z * n + y) * n + x;
}

/* Load a volume from SPEC:
 *   phantom:head | phantom:sphere | phantom:box64      built-in (see volume.c)
 *   mrbrain | engine | brainsmall                     files fetched by `make data` into the
 *                                                     data folder ($MP2_DATA, default data/)
 *   raw:PATH:NXxNYxNZ[:u8|u16le|u16be]                headerless, x fastest
 *   den:PATH                                          VolPack .den
 *   nifti:PATH                                        NIfTI-1 single file, .nii or .nii.gz
 * size: the cube edge wanted (a power of two 16..512), or 0 for the natural one (the smallest
 * power of two holding the data; 64 for phantoms; box64 is always defined on 64³ and scaled). */
int vol_load(const char *spec, uint32_t size, vol_t *out);

/* An empty cube of edge n (zeros). */
void vol_alloc(vol_t *vol, uint32_t n);
void vol_free(vol_t *vol);

/* Place a w×h×d 8-bit volume, centred, into the smallest power-of-two cube (≥ VOL_MIN_N)
 * that holds it.  Fails if any dimension exceeds VOL_MAX_N (what names the source in errors). */
int vol_pad(const uint8_t *data, const uint32_t dim[3], const char *what, vol_t *out);

/* Resample the cube to edge n (a power of two): box average down, trilinear up. */
void vol_resample(vol_t *vol, uint32_t n);

/* Built-in phantoms at edge n; name is "head", "sphere" or "box64".  Returns -1 if unknown. */
int vol_phantom(const char *name, uint32_t n, vol_t *out);

/* 1 if n is a power of two in VOL_MIN_N..VOL_MAX_N. */
int vol_valid_n(uint32_t n);

#endif
