#pragma once
// One RAII owner per SUNDIALS object the simulator uses (sim is the only module that links
// SUNDIALS; include this header only from its .cpp files). Each owner is move-only, frees its
// object exactly once, and converts implicitly to the raw handle, so the C calls read as in the
// SUNDIALS examples. A failed creation is a broken invariant (FLGRIP_DEMAND). Declare the owners
// in the order context, vectors, matrix, linear solver, CVODE memory: members are destroyed in
// reverse, so the integrator goes first and the context last, as SUNDIALS requires.
#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <utility>

#include "flgrip/core/error.hpp"

namespace flgrip::sim::sundials {

/// Owns a handle H (a pointer type) and frees it with Free{}(h).
template <class H, class Free>
class Owner {
 public:
  Owner() = default;
  explicit Owner(H handle) : handle_(handle) { FLGRIP_DEMAND(handle_ != nullptr); }
  ~Owner() { reset(); }
  Owner(const Owner&) = delete;
  Owner& operator=(const Owner&) = delete;
  Owner(Owner&& other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}
  Owner& operator=(Owner&& other) noexcept {
    if (this != &other) {
      reset();
      handle_ = std::exchange(other.handle_, nullptr);
    }
    return *this;
  }
  operator H() const { return handle_; }  // NOLINT(google-explicit-constructor): reads as the C API
  H get() const { return handle_; }
  void reset() {
    if (handle_ != nullptr) Free{}(handle_);
    handle_ = nullptr;
  }

 private:
  H handle_ = nullptr;
};

struct FreeContext {
  void operator()(SUNContext c) const { SUNContext_Free(&c); }
};
struct FreeVector {
  void operator()(N_Vector v) const { N_VDestroy(v); }
};
struct FreeMatrix {
  void operator()(SUNMatrix m) const { SUNMatDestroy(m); }
};
struct FreeLinearSolver {
  void operator()(SUNLinearSolver s) const { SUNLinSolFree(s); }
};
struct FreeCvode {
  void operator()(void* mem) const { CVodeFree(&mem); }
};

/// SUNContext (SUNContext_Create / SUNContext_Free).
class Context : public Owner<SUNContext, FreeContext> {
 public:
  Context() : Owner(create()) {}

 private:
  static SUNContext create() {
    SUNContext c = nullptr;
    FLGRIP_DEMAND(SUNContext_Create(nullptr, &c) == 0);
    return c;
  }
};

/// A serial N_Vector of `length` entries (N_VNew_Serial / N_VDestroy).
class Vector : public Owner<N_Vector, FreeVector> {
 public:
  Vector() = default;
  Vector(sunindextype length, SUNContext context) : Owner(N_VNew_Serial(length, context)) {}
  double* data() const { return N_VGetArrayPointer(get()); }
};

/// `count` clones of a vector (N_VCloneVectorArray / N_VDestroyVectorArray); count 0 holds none
/// and converts to nullptr.
class VectorArray {
 public:
  VectorArray() = default;
  VectorArray(int count, N_Vector like) : vectors_(count > 0 ? N_VCloneVectorArray(count, like) : nullptr), count_(count) {
    FLGRIP_DEMAND(count >= 0 && (count == 0 || vectors_ != nullptr));
  }
  ~VectorArray() { reset(); }
  VectorArray(const VectorArray&) = delete;
  VectorArray& operator=(const VectorArray&) = delete;
  VectorArray(VectorArray&& other) noexcept
      : vectors_(std::exchange(other.vectors_, nullptr)), count_(std::exchange(other.count_, 0)) {}
  VectorArray& operator=(VectorArray&& other) noexcept {
    if (this != &other) {
      reset();
      vectors_ = std::exchange(other.vectors_, nullptr);
      count_ = std::exchange(other.count_, 0);
    }
    return *this;
  }
  operator N_Vector*() const { return vectors_; }  // NOLINT(google-explicit-constructor)
  int size() const { return count_; }
  void reset() {
    if (vectors_ != nullptr) N_VDestroyVectorArray(vectors_, count_);
    vectors_ = nullptr;
    count_ = 0;
  }

 private:
  N_Vector* vectors_ = nullptr;
  int count_ = 0;
};

/// A dense rows x cols SUNMatrix (SUNDenseMatrix / SUNMatDestroy).
class DenseMatrix : public Owner<SUNMatrix, FreeMatrix> {
 public:
  DenseMatrix() = default;
  DenseMatrix(sunindextype rows, sunindextype cols, SUNContext context) : Owner(SUNDenseMatrix(rows, cols, context)) {}
};

/// The dense direct linear solver for y and A (SUNLinSol_Dense / SUNLinSolFree).
class DenseLinearSolver : public Owner<SUNLinearSolver, FreeLinearSolver> {
 public:
  DenseLinearSolver() = default;
  DenseLinearSolver(N_Vector y, SUNMatrix A, SUNContext context) : Owner(SUNLinSol_Dense(y, A, context)) {}
};

/// CVODE(S) integrator memory for the linear multistep method `lmm` (CV_ADAMS, CV_BDF)
/// (CVodeCreate / CVodeFree).
class CvodeMemory : public Owner<void*, FreeCvode> {
 public:
  CvodeMemory() = default;
  CvodeMemory(int lmm, SUNContext context) : Owner(CVodeCreate(lmm, context)) {}
};

}  // namespace flgrip::sim::sundials
