// remarl/nn.hpp — the neural-network layer: flat-parameter MLP and GRU, Adam, clipping, schedules, distributions.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_HPP
#define REMARL_NN_HPP

#include "remarl/nn/activation.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/nn/dense_gru_dense.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/gaussian.hpp"
#include "remarl/nn/gradient_check.hpp"
#include "remarl/nn/gru.hpp"
#include "remarl/nn/gumbel_softmax.hpp"
#include "remarl/nn/linear_schedule.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/nn/sequential.hpp"

#endif  // REMARL_NN_HPP
