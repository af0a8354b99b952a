/* qemu's mps2-an386 (Cortex-M4) and mps2-an500 (Cortex-M7): 4 MB of SSRAM at 0 holds the
   code and the test vector, 4 MB at 0x20000000 the data. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
