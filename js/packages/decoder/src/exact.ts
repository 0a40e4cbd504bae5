// Exact integer helpers on float64 numbers.  Every integer the decoder handles is
// below 2^53 in magnitude (README: "Exact arithmetic"), where float64 addition,
// subtraction and multiplication of integers are exact; these supply the operations
// that 32-bit bitwise operators would get wrong.

export const TWO_32 = 4294967296;

/** Floor division `a // b` for integers `|a| < 2^53`, `b > 0`: `Math.floor(a / b)` (spec
 * 1.1).  Exact: if `a / b` is not an integer, it is at least `1 / b` from the next
 * integer, and the division rounds it by at most `|a / b| 2^-53 < 1 / b`. */
export function floorDiv(a: number, b: number): number {
  return Math.floor(a / b);
}

/** `bitlength(x)` of spec sections 5.1 and 8: the number of binary digits of `x >= 0`. */
export function bitLength(x: number): number {
  if (x < TWO_32) return 32 - Math.clz32(x);
  return 64 - Math.clz32(Math.floor(x / TWO_32));
}

/** `sign(x)`: 1, 0 or -1.  Without branches (V8 turns each comparison into a 0 or 1):
 * the signs of residuals and their sums are unpredictable, and a mispredicted branch
 * costs more than the two comparisons. */
export function sign(x: number): number {
  return Number(x > 0) - Number(x < 0);
}
