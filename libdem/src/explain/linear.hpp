// The small dense least squares the explain loop is built on: a residual vector per run, a few columns
// (a module's signature, the nuisance parameters'), normal equations.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace dem::explain {

using Vector = std::vector<double>;

double Norm2(const Vector& v);
double Dot(const Vector& x, const Vector& y);

// The inverse of a small symmetric positive matrix by Gauss-Jordan with partial pivoting; false where a
// pivot falls below `tolerance` of its diagonal's value there (a direction the matrix does not span).
bool InvertSmall(std::vector<Vector> a, std::vector<Vector>* inverse, double tolerance);

// The mean of misfits (each divided by the count first), and their sample standard deviation (0 for
// fewer than two).
double Mean(const std::vector<double>& values);
double StandardDeviation(const std::vector<double>& values);

// min over x of |r + sum_j x_j c_j|^2 (normal equations, at most a few columns); x_0 >= 0 when
// `first_nonnegative` (a module can only be added). Returns x; `left` gets the residual's norm^2.
// `first_noise`, the expected part of |c_0|^2 that is c_0's noise, is taken out of the normal equations
// (errors in the variables: the noise would shrink x_0), down to at most half of |c_0|^2.
Vector LeastSquares(const Vector& r, const std::vector<Vector>& columns, bool first_nonnegative, double* left,
                    double first_noise = 0.0);

// `v` less its least-squares part along the nuisance parameters' signatures (what they cannot take up).
Vector WithoutNuisance(Vector v, const std::vector<Vector>& nuisance);

// Each vector less the vectors' mean (each run's residual about its ensemble's mean).
std::vector<Vector> AboutTheirMean(std::vector<Vector> v);

// The standard deviation of the first coefficient x_0 of the least-squares step min |r + A x|^2, to
// first order, when r's noise is independent with the variance `noise` gives each key, and the first
// column's with the variance `column_noise` gives it: from r, [(A'A)^-1 A'CA (A'A)^-1]_00; from the
// column, a change d of it moves x_0 by -sum_k d_k (G_00 left_k + x_0 p_k), with G = (A'A)^-1, p the
// first row of G A' and `left` the residual after the step.
double StepDeviation(const std::vector<Vector>& columns, const std::map<std::string, double>& noise,
                     const std::map<std::string, double>& column_noise, const std::vector<std::string>& keys,
                     const Vector& left, double x0);

}  // namespace dem::explain
